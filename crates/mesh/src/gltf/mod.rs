//! glTF 2.0: reading `.gltf`/`.glb` ([`read`]) and writing binary glTF ([`write`]). The
//! reader's safety checks live apart: buffers ([`buffers`]) and accessors ([`accessor`]).

mod accessor;
mod buffers;
mod read;
mod write;

pub(crate) use read::parse_gltf;
pub use write::{
    GlbTexture, MorphTarget, write_glb, write_glb_colored, write_glb_colored_to,
    write_glb_textured, write_glb_textured_to, write_glb_to, write_glb_with_morph_targets,
    write_glb_with_morph_targets_to,
};
