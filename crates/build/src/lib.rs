//! Building a morphable model from meshes (CAFM §2.1–2.2).
