//! What the gltf crate's accessor readers assume without checking, checked before they
//! run: types, counts and byte ranges against the bytes actually loaded, and the order
//! and range of sparse substitution indices.

use ::gltf::accessor::{DataType, Dimensions};

use crate::error::SparseIndexProblem;

/// Why an accessor cannot be read as it stands.
pub(crate) enum AccessorFault {
    /// Its type, count or byte ranges are wrong (said in words, for a format error).
    Layout(String),
    /// A sparse substitution index is beyond the accessor or out of order.
    SparseIndex {
        /// The substitution's position in the sparse index list.
        entry: usize,
        /// The index it holds.
        index: u32,
        /// What is wrong with it.
        problem: SparseIndexProblem,
    },
}

impl From<String> for AccessorFault {
    fn from(m: String) -> Self {
        AccessorFault::Layout(m)
    }
}

/// Checks what the gltf crate's accessor readers assume without checking (they
/// `debug_assert`, `unreachable!`, compute unchecked offsets or allocate `count`
/// elements): the component type and shape, a non-zero count, byte ranges that fit in
/// their buffer views, and views that fit in the bytes actually loaded (`buffers`).
/// A sparse accessor without a view is all zeros plus its substitutions; its `count`
/// is bounded by no data, so it must not describe more bytes than the file's buffers
/// hold in all (`total`). Keeps a malformed file an error rather than a panic or an
/// allocation of terabytes.
pub(crate) fn check_accessor(
    acc: &::gltf::Accessor<'_>,
    types: &[DataType],
    dims: Dimensions,
    buffers: &[Vec<u8>],
    total: usize,
) -> Result<(), AccessorFault> {
    if !types.contains(&acc.data_type()) || acc.dimensions() != dims {
        return Err(format!(
            "unexpected type {:?} {:?}",
            acc.dimensions(),
            acc.data_type()
        )
        .into());
    }
    if acc.count() == 0 {
        return Err(AccessorFault::Layout("count is 0".into()));
    }
    if let Some(view) = acc.view() {
        check_range(&view, acc.offset(), acc.count(), acc.size(), buffers)?;
    } else if acc.sparse().is_some() {
        let bytes = acc.count().checked_mul(acc.size());
        if bytes.is_none_or(|b| b > total) {
            return Err(format!(
                "sparse accessor of {} elements without a buffer view describes more bytes \
                 than the file's buffers hold ({total})",
                acc.count()
            )
            .into());
        }
    } else {
        return Err(AccessorFault::Layout(
            "no buffer view and not sparse".into(),
        ));
    }
    if let Some(sp) = acc.sparse() {
        if sp.count() == 0 || sp.count() > acc.count() {
            return Err(
                format!("sparse count {} is not in 1..={}", sp.count(), acc.count()).into(),
            );
        }
        let (idx, val) = (sp.indices(), sp.values());
        check_range(
            &idx.view(),
            idx.offset(),
            sp.count(),
            idx.index_type().size(),
            buffers,
        )
        .map_err(|m| format!("sparse indices: {m}"))?;
        check_range(&val.view(), val.offset(), sp.count(), acc.size(), buffers)
            .map_err(|m| format!("sparse values: {m}"))?;
        check_sparse_indices(&sp, acc.count(), buffers)?;
    }
    Ok(())
}

/// Every substitution index of a sparse accessor (whose byte range [`check_range`] has
/// checked) is below the accessor's `count` and above the one before it, as glTF
/// requires: the gltf crate's reader substitutes while walking the elements in order,
/// so an index beyond them or out of order would be dropped without a word.
fn check_sparse_indices(
    sp: &::gltf::accessor::sparse::Sparse<'_>,
    count: usize,
    buffers: &[Vec<u8>],
) -> Result<(), AccessorFault> {
    use ::gltf::accessor::sparse::IndexType;
    let idx = sp.indices();
    let view = idx.view();
    let size = idx.index_type().size();
    let stride = view.stride().unwrap_or(size);
    let data = buffers
        .get(view.buffer().index())
        .map_or(&[][..], Vec::as_slice);
    let start = view.offset() + idx.offset();
    let mut previous: Option<u32> = None;
    for entry in 0..sp.count() {
        let at = start + entry * stride;
        let Some(b) = data.get(at..at + size) else {
            return Err(format!("sparse indices: entry {entry} lies outside its buffer").into());
        };
        let index = match idx.index_type() {
            IndexType::U8 => u32::from(b[0]),
            IndexType::U16 => u32::from(u16::from_le_bytes([b[0], b[1]])),
            IndexType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        };
        let problem = if index as usize >= count {
            Some(SparseIndexProblem::OutOfRange { count })
        } else {
            previous
                .filter(|&p| index <= p)
                .map(|previous| SparseIndexProblem::NotIncreasing { previous })
        };
        if let Some(problem) = problem {
            return Err(AccessorFault::SparseIndex {
                entry,
                index,
                problem,
            });
        }
        previous = Some(index);
    }
    Ok(())
}

/// `count` elements of `size` bytes from `offset` fit in `view`, and `view` in the
/// bytes its buffer actually has.
fn check_range(
    view: &::gltf::buffer::View<'_>,
    offset: usize,
    count: usize,
    size: usize,
    buffers: &[Vec<u8>],
) -> Result<(), String> {
    let stride = view.stride().unwrap_or(size);
    if stride < size {
        return Err(format!(
            "byte stride {stride} below the element size {size}"
        ));
    }
    let have = buffers.get(view.buffer().index()).map_or(0, Vec::len);
    let view_end = view.offset().checked_add(view.length());
    if view_end.is_none_or(|e| e > have) {
        return Err(format!(
            "buffer view {} (bytes {}..+{}) exceeds its buffer {} ({have} bytes)",
            view.index(),
            view.offset(),
            view.length(),
            view.buffer().index()
        ));
    }
    let end = count
        .checked_sub(1)
        .and_then(|c| c.checked_mul(stride))
        .and_then(|b| b.checked_add(offset))
        .and_then(|b| b.checked_add(size));
    match end {
        Some(end) if end <= view.length() => Ok(()),
        None if count == 0 => Err("count is 0".into()),
        _ => Err(format!(
            "{count} elements from byte {offset} exceed buffer view {} ({} bytes)",
            view.index(),
            view.length()
        )),
    }
}
