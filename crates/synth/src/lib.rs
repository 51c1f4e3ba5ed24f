//! Procedural cat-like head meshes in dense correspondence.
