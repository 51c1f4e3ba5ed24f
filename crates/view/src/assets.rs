//! The page's own files and the vendored three.js (`web/vendor/README.md`: version, licence,
//! hashes), embedded in the binary so the viewer works offline.

/// One embedded file.
#[derive(Debug)]
pub(crate) struct Asset {
    /// Its path under `/assets/`.
    pub(crate) name: &'static str,
    /// `Content-Type`.
    pub(crate) mime: &'static str,
    /// The bytes.
    pub(crate) bytes: &'static [u8],
}

macro_rules! asset {
    ($name:literal, $mime:expr, $file:literal) => {
        Asset {
            name: $name,
            mime: $mime,
            bytes: include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/web/", $file)),
        }
    };
}

const JS: &str = "text/javascript; charset=utf-8";

/// Every file under `/assets/`.
pub(crate) const ASSETS: &[Asset] = &[
    asset!("style.css", "text/css; charset=utf-8", "style.css"),
    asset!("favicon.svg", "image/svg+xml", "favicon.svg"),
    asset!("common.js", JS, "common.js"),
    asset!("index.js", JS, "index.js"),
    asset!("row.js", JS, "row.js"),
    asset!("three/three.module.js", JS, "vendor/three/three.module.js"),
    asset!("three/three.core.js", JS, "vendor/three/three.core.js"),
    asset!(
        "three/addons/loaders/GLTFLoader.js",
        JS,
        "vendor/three/addons/loaders/GLTFLoader.js"
    ),
    asset!(
        "three/addons/loaders/OBJLoader.js",
        JS,
        "vendor/three/addons/loaders/OBJLoader.js"
    ),
    asset!(
        "three/addons/loaders/PLYLoader.js",
        JS,
        "vendor/three/addons/loaders/PLYLoader.js"
    ),
    asset!(
        "three/addons/controls/OrbitControls.js",
        JS,
        "vendor/three/addons/controls/OrbitControls.js"
    ),
    asset!(
        "three/addons/utils/BufferGeometryUtils.js",
        JS,
        "vendor/three/addons/utils/BufferGeometryUtils.js"
    ),
    asset!(
        "three/addons/utils/SkeletonUtils.js",
        JS,
        "vendor/three/addons/utils/SkeletonUtils.js"
    ),
    asset!(
        "three/LICENSE",
        "text/plain; charset=utf-8",
        "vendor/three/LICENSE"
    ),
];

/// The index page: the shared head, then its body.
pub(crate) const INDEX_HTML: &[u8] = concat!(
    include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/web/head.html")),
    include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/web/index.html"))
)
.as_bytes();
/// The row page: the shared head, then its body.
pub(crate) const ROW_HTML: &[u8] = concat!(
    include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/web/head.html")),
    include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/web/row.html"))
)
.as_bytes();

/// The embedded file at `/assets/NAME`.
pub(crate) fn find(name: &str) -> Option<&'static Asset> {
    ASSETS.iter().find(|a| a.name == name)
}
