//! What `/api/rows` and the pages ask: a sort key, filters and a name search, turned into an
//! order of row indices (cached per snapshot).

use std::cmp::Ordering;

use crate::snapshot::Snapshot;

/// The largest page `/api/rows` returns.
pub(crate) const MAX_LIMIT: usize = 1000;

/// A parsed query string of `/api/rows` or `/api/row`.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Query {
    /// `name`, `rmse`, `uncertainty`, `lolo`, `row` or any numeric column of `params.csv`.
    pub(crate) sort: String,
    /// Largest first.
    pub(crate) desc: bool,
    /// Keep failed rows (with the other kept kinds).
    pub(crate) failed: bool,
    /// Keep fitted rows whose fit did not converge.
    pub(crate) unconverged: bool,
    /// Keep flagged rows.
    pub(crate) flagged: bool,
    /// Keep images whose key contains this (case-insensitive).
    pub(crate) search: String,
    /// First row of the page.
    pub(crate) offset: usize,
    /// Rows in the page.
    pub(crate) limit: usize,
    /// `/api/row`'s image key.
    pub(crate) image: Option<String>,
    /// Only these keys of each row (`fields=image,rmse_px,…`); every key when empty.
    pub(crate) fields: Vec<String>,
}

/// Why a query string was refused (a 400).
#[derive(Debug, PartialEq)]
pub(crate) struct BadQuery(pub(crate) String);

impl Query {
    /// Parses `a=b&c=d` (percent-encoded, `+` as space).
    pub(crate) fn parse(qs: &str) -> Result<Query, BadQuery> {
        let mut q = Query {
            sort: "row".into(),
            limit: 100,
            ..Query::default()
        };
        for pair in qs.split('&').filter(|p| !p.is_empty()) {
            let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
            let v = urlencoding::decode(&v.replace('+', " "))
                .map_err(|_| BadQuery(format!("`{k}` is not UTF-8")))?
                .into_owned();
            let number = |v: &str| {
                v.parse::<usize>()
                    .map_err(|_| BadQuery(format!("`{k}={v}` is not a whole number")))
            };
            match k {
                "sort" => match v.strip_prefix('-') {
                    Some(s) => (q.sort, q.desc) = (s.to_string(), true),
                    None => q.sort = v,
                },
                "filter" => {
                    for f in v.split(',').filter(|f| !f.is_empty()) {
                        match f {
                            "failed" => q.failed = true,
                            "unconverged" => q.unconverged = true,
                            "flagged" => q.flagged = true,
                            other => {
                                return Err(BadQuery(format!(
                                    "filter `{other}`: expected failed, unconverged or flagged"
                                )));
                            }
                        }
                    }
                }
                "q" => q.search = v.to_lowercase(),
                "offset" => q.offset = number(&v)?,
                "limit" => q.limit = number(&v)?.min(MAX_LIMIT),
                "image" => q.image = Some(v),
                "fields" => {
                    q.fields = v
                        .split(',')
                        .filter(|f| !f.is_empty())
                        .map(str::to_string)
                        .collect()
                }
                // Cache busters and the like are ignored, as browsers expect.
                _ => {}
            }
        }
        Ok(q)
    }

    /// The cache key of the order (sort, filters, search; not the page).
    fn key(&self) -> String {
        format!(
            "{}|{}|{}{}{}|{}",
            self.sort,
            self.desc,
            self.failed as u8,
            self.unconverged as u8,
            self.flagged as u8,
            self.search
        )
    }

    /// The query string of the order (for links that keep it).
    pub(crate) fn order_string(&self) -> String {
        let mut s = format!(
            "sort={}{}",
            if self.desc { "-" } else { "" },
            urlencoding::encode(&self.sort)
        );
        let filters: Vec<&str> = [
            (self.failed, "failed"),
            (self.unconverged, "unconverged"),
            (self.flagged, "flagged"),
        ]
        .into_iter()
        .filter_map(|(on, n)| on.then_some(n))
        .collect();
        if !filters.is_empty() {
            s.push_str("&filter=");
            s.push_str(&filters.join(","));
        }
        if !self.search.is_empty() {
            s.push_str("&q=");
            s.push_str(&urlencoding::encode(&self.search));
        }
        s
    }
}

/// Whether the row's fit failed.
pub(crate) fn failed(snap: &Snapshot, row: usize) -> bool {
    snap.table.text("status", row) != "ok"
}

/// Whether the row was fitted but did not converge.
pub(crate) fn unconverged(snap: &Snapshot, row: usize) -> bool {
    !failed(snap, row)
        && snap
            .table
            .column("converged")
            .is_some_and(|c| c.text(row) == "false")
}

/// The row's uncertainty: the largest posterior sd of its three angles (degrees), from the
/// `uncertainty` output's columns (NaN without them).
pub(crate) fn uncertainty(snap: &Snapshot, row: usize) -> f64 {
    ["sd_pitch", "sd_yaw", "sd_roll"]
        .iter()
        .map(|c| snap.table.num(c, row))
        .fold(f64::NAN, f64::max)
}

/// The sort value of `row` under `sort` (NaN sorts last either way).
fn sort_value(snap: &Snapshot, sort: &str, row: usize) -> f64 {
    match sort {
        "rmse" => snap.table.num("rmse_px", row),
        "uncertainty" => uncertainty(snap, row),
        "lolo" => snap.lolo(row),
        "row" => row as f64,
        column => snap.table.num(column, row),
    }
}

/// Whether `sort` names something rows can be sorted by.
pub(crate) fn sortable(snap: &Snapshot, sort: &str) -> bool {
    matches!(sort, "name" | "rmse" | "uncertainty" | "lolo" | "row")
        || matches!(snap.table.column(sort), Some(crate::table::Column::Num(_)))
}

/// The rows the query keeps, in its order.
pub(crate) fn order(snap: &Snapshot, q: &Query) -> std::sync::Arc<Vec<u32>> {
    snap.order(&q.key(), || {
        let any_filter = q.failed || q.unconverged || q.flagged;
        let mut rows: Vec<u32> = (0..snap.table.len)
            .filter(|&r| {
                !any_filter
                    || (q.failed && failed(snap, r))
                    || (q.unconverged && unconverged(snap, r))
                    || (q.flagged && snap.flagged(r))
            })
            .filter(|&r| {
                q.search.is_empty() || snap.table.image(r).to_lowercase().contains(&q.search)
            })
            .map(|r| r as u32)
            .collect();
        if q.sort == "name" {
            rows.sort_by(|&a, &b| {
                let o = snap
                    .table
                    .image(a as usize)
                    .cmp(snap.table.image(b as usize));
                if q.desc { o.reverse() } else { o }
            });
        } else {
            let keys: Vec<f64> = (0..snap.table.len)
                .map(|r| sort_value(snap, &q.sort, r))
                .collect();
            rows.sort_by(|&a, &b| {
                let (x, y) = (keys[a as usize], keys[b as usize]);
                match (x.is_nan(), y.is_nan()) {
                    (true, true) => a.cmp(&b),
                    (true, false) => Ordering::Greater,
                    (false, true) => Ordering::Less,
                    _ => {
                        let o = x.total_cmp(&y);
                        (if q.desc { o.reverse() } else { o }).then(a.cmp(&b))
                    }
                }
            });
        }
        rows
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_sorts_filters_and_pages() {
        let q = Query::parse("sort=-rmse&filter=failed,flagged&q=Cat%2F0&offset=5&limit=5000&_=1")
            .unwrap();
        assert_eq!((q.sort.as_str(), q.desc), ("rmse", true));
        assert!(q.failed && q.flagged && !q.unconverged);
        assert_eq!(q.search, "cat/0");
        assert_eq!((q.offset, q.limit), (5, MAX_LIMIT));
        assert_eq!(
            q.order_string(),
            "sort=-rmse&filter=failed,flagged&q=cat%2F0"
        );
        assert!(Query::parse("limit=-1").is_err());
        assert!(Query::parse("filter=nope").is_err());
        assert!(Query::parse("q=%FF").is_err());
    }
}
