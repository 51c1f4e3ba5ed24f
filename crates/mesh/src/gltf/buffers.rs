//! A glTF's buffers: the GLB binary chunk, base64 `data:` URIs, or files inside the glTF
//! file's own folder; nothing else is read.

use std::path::{Path, PathBuf};

use crate::error::MeshError;
use crate::file::read_regular_file;

/// Why a buffer could not be loaded: a message for the glTF file, or an error that
/// names the buffer's own file.
pub(crate) enum BufferError {
    /// What is wrong, said of the glTF file.
    Message(String),
    /// An error reading the buffer's own file, which it names.
    Mesh(MeshError),
}

impl From<String> for BufferError {
    fn from(m: String) -> Self {
        BufferError::Message(m)
    }
}

/// The data of every buffer, each exactly its declared `byteLength` (a GLB's binary
/// chunk may carry up to 3 padding bytes more, which are dropped).
///
/// A buffer without a URI is the GLB binary chunk. A `data:` URI must be base64. Any
/// other URI must be a relative path (percent-decoded) with no `..` component and no
/// scheme, whose canonical path lies inside the canonical `folder` (so a symlink
/// cannot lead out) and is a regular file, of which only `byteLength` bytes are read.
/// Without a `folder` (bytes read from memory) no external file is read at all.
pub(crate) fn load_buffers(
    doc: &::gltf::Document,
    blob: Option<&[u8]>,
    folder: Option<&Path>,
) -> Result<Vec<Vec<u8>>, BufferError> {
    use base64::Engine as _;
    let mut out = Vec::new();
    for buffer in doc.buffers() {
        let i = buffer.index();
        let len = buffer.length();
        let (data, source) = match buffer.source() {
            ::gltf::buffer::Source::Bin => {
                let blob = blob.ok_or_else(|| {
                    format!("buffer {i} has no URI and the file has no GLB binary chunk")
                })?;
                (blob.to_vec(), "the GLB binary chunk".to_string())
            }
            ::gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                let (head, payload) = uri
                    .split_once(',')
                    .ok_or_else(|| format!("buffer {i}: malformed data: URI (no comma)"))?;
                if !head.ends_with(";base64") {
                    return Err(format!(
                        "buffer {i}: only base64 data: URIs are supported, found {head:?}"
                    )
                    .into());
                }
                let data = base64::engine::general_purpose::STANDARD
                    .decode(payload)
                    .map_err(|e| format!("buffer {i}: bad base64 in its data: URI: {e}"))?;
                (data, "its data: URI".to_string())
            }
            ::gltf::buffer::Source::Uri(uri) => {
                let path = external_path(folder, uri).map_err(|m| format!("buffer {i}: {m}"))?;
                let data = read_regular_file(&path, Some(len as u64)).map_err(BufferError::Mesh)?;
                (data, format!("{}", path.display()))
            }
        };
        if data.len() < len {
            return Err(format!(
                "buffer {i} declares {len} bytes, {source} holds {}",
                data.len()
            )
            .into());
        }
        let mut data = data;
        data.truncate(len);
        out.push(data);
    }
    Ok(out)
}

/// The file a buffer URI names, if it is a relative path that stays inside `folder`.
fn external_path(folder: Option<&Path>, uri: &str) -> Result<PathBuf, String> {
    let Some(folder) = folder else {
        return Err(format!(
            "external file {uri:?} is not read: the glTF was given as bytes, without a folder"
        ));
    };
    let refuse = |why: &str| {
        Err(format!(
            "refusing buffer URI {uri:?}: {why}; only the GLB binary chunk, data: URIs and \
             relative paths inside the glTF file's folder are read"
        ))
    };
    // A scheme (`http:`, `file:`) or a drive letter (`C:`) before the first slash.
    if uri
        .split(['/', '\\'])
        .next()
        .is_some_and(|first| first.contains(':'))
    {
        return refuse("a URI scheme");
    }
    let decoded = match urlencoding::decode(uri) {
        Ok(d) => d.into_owned(),
        Err(_) => return refuse("its percent-encoding is not UTF-8"),
    };
    if decoded.contains('\0') {
        return refuse("a NUL byte");
    }
    let rel = Path::new(&decoded);
    if decoded.starts_with(['/', '\\']) || rel.is_absolute() || rel.has_root() {
        return refuse("an absolute path");
    }
    if rel.components().any(|c| {
        !matches!(
            c,
            std::path::Component::Normal(_) | std::path::Component::CurDir
        )
    }) || decoded.split(['/', '\\']).any(|c| c == "..")
    {
        return refuse("a path leaving the folder (`..`)");
    }
    let base = folder
        .canonicalize()
        .map_err(|e| format!("cannot resolve the folder {}: {e}", folder.display()))?;
    let joined = folder.join(rel);
    let target = joined
        .canonicalize()
        .map_err(|e| format!("cannot open {}: {e}", joined.display()))?;
    if !target.starts_with(&base) {
        return refuse(&format!(
            "it resolves to {}, outside {} (a symlink)",
            target.display(),
            base.display()
        ));
    }
    Ok(target)
}
