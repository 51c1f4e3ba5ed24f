//! Thumbnails of the overlays for the grid, made on first request and kept in memory (never
//! written into the run): at most [`MAX_SIDE`] pixels a side, JPEG, within a byte budget
//! from which the oldest are dropped first.

use std::collections::{HashMap, VecDeque};
use std::path::Path;
use std::sync::{Arc, Mutex};

use cafm_render::Image;

/// The longest side of a thumbnail, in pixels (the grid shows them at most 180 wide, so
/// this is sharp on a 2× screen).
pub const MAX_SIDE: u32 = 360;
/// JPEG quality of a thumbnail.
const QUALITY: u8 = 82;

/// The cache: (generation id, row) → JPEG bytes.
#[derive(Debug)]
pub(crate) struct Thumbs {
    budget: usize,
    inner: Mutex<Inner>,
}

#[derive(Debug, Default)]
struct Inner {
    bytes: usize,
    map: HashMap<(String, u32), Arc<Vec<u8>>>,
    age: VecDeque<(String, u32)>,
}

/// A thumbnail of the picture in `bytes`: JPEG, the longest side at most [`MAX_SIDE`].
pub(crate) fn make(bytes: &[u8]) -> Result<Vec<u8>, cafm_render::RenderError> {
    let img = Image::decode(bytes)?;
    let (w, h) = (img.width(), img.height());
    let s = (MAX_SIDE as f64 / w.max(h) as f64).min(1.0);
    let (tw, th) = (
        ((w as f64 * s).round() as u32).max(1),
        ((h as f64 * s).round() as u32).max(1),
    );
    img.downscaled(tw, th)?.encode_jpeg(QUALITY)
}

impl Thumbs {
    /// An empty cache holding at most `budget` bytes of thumbnails.
    pub(crate) fn new(budget: usize) -> Thumbs {
        Thumbs {
            budget,
            inner: Mutex::new(Inner::default()),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The thumbnail of row `row` of generation `id`, made from the file `source` if not
    /// cached. `None` when the file cannot be read or is not a picture.
    pub(crate) fn get(&self, id: &str, row: u32, source: &Path) -> Option<Arc<Vec<u8>>> {
        self.get_with(id, row, || make(&std::fs::read(source).ok()?).ok())
    }

    /// The bytes kept for row `row` of generation `id`, made by `make` if not cached (the
    /// cache also keeps the meshes a run without meshes has made on request).
    pub(crate) fn get_with(
        &self,
        id: &str,
        row: u32,
        make: impl FnOnce() -> Option<Vec<u8>>,
    ) -> Option<Arc<Vec<u8>>> {
        let key = (id.to_string(), row);
        if let Some(t) = self.lock().map.get(&key) {
            return Some(Arc::clone(t));
        }
        // Made outside the lock: two requests for one new entry may both make it.
        let thumb = Arc::new(make()?);
        let mut inner = self.lock();
        if thumb.len() > self.budget {
            return Some(thumb);
        }
        while inner.bytes + thumb.len() > self.budget {
            let Some(old) = inner.age.pop_front() else {
                break;
            };
            if let Some(t) = inner.map.remove(&old) {
                inner.bytes -= t.len();
            }
        }
        if inner.map.insert(key.clone(), Arc::clone(&thumb)).is_none() {
            inner.bytes += thumb.len();
            inner.age.push_back(key);
        }
        Some(thumb)
    }

    /// Bytes held now.
    #[cfg(test)]
    fn held(&self) -> usize {
        self.lock().bytes
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cafm_render::Rgb;

    #[test]
    fn thumbnails_are_small_jpegs_of_the_picture_within_the_budget() {
        let tmp = tempfile::tempdir().unwrap();
        let mut img = Image::new(1000, 500, Rgb([200, 30, 40])).unwrap();
        img.fill_rect(0, 0, 500, 500, Rgb([10, 20, 250]), 1.0);
        let path = tmp.path().join("o.png");
        std::fs::write(&path, img.encode_png().unwrap()).unwrap();
        let t = make(&std::fs::read(&path).unwrap()).unwrap();
        assert_eq!(&t[..3], &[0xFF, 0xD8, 0xFF], "a JPEG");
        let back = Image::decode(&t).unwrap();
        assert_eq!((back.width(), back.height()), (MAX_SIDE, MAX_SIDE / 2));
        let (l, r) = (back.pixel(40, 90).0, back.pixel(320, 90).0);
        for (got, want) in [(l, [10, 20, 250]), (r, [200, 30, 40])] {
            for c in 0..3 {
                assert!((got[c] as i32 - want[c]).abs() <= 12, "{got:?} vs {want:?}");
            }
        }
        let cache = Thumbs::new(t.len() * 2 + 10);
        for row in 0..5 {
            assert_eq!(*cache.get("1", row, &path).unwrap(), t);
            assert!(cache.held() <= t.len() * 2 + 10);
        }
        assert!(cache.get("1", 9, &tmp.path().join("none.png")).is_none());
    }
}
