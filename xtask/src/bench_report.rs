//! `cargo xtask bench`: runs the criterion suites and turns criterion's saved estimates
//! into `docs/BENCHMARKS.md` — one table per group, sizes as columns, and for the obvhs
//! groups each engine's time relative to accel's.

use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// One benchmark's saved result.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Criterion group.
    pub group: String,
    /// Function within the group.
    pub function: String,
    /// Parameter (a size), empty when the benchmark has none.
    pub value: String,
    /// Median time per iteration, nanoseconds.
    pub median_ns: f64,
    /// Elements per iteration, when the benchmark declares a throughput.
    pub elements: Option<u64>,
}

/// Reads every `*/new/benchmark.json` + `estimates.json` pair under `root` whose estimates
/// were written at or after `since` (all of them for `None`), so that results of
/// benchmarks that no longer exist stay out of the report.
pub fn read_estimates(root: &Path, since: Option<SystemTime>) -> Result<Vec<Estimate>, String> {
    let mut found = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let entries = std::fs::read_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                if path.file_name().is_some_and(|n| n == "new") {
                    let fresh = since.is_none_or(|t| {
                        std::fs::metadata(path.join("estimates.json"))
                            .and_then(|m| m.modified())
                            .is_ok_and(|m| m >= t)
                    });
                    if !fresh {
                        continue;
                    }
                    if let Some(e) = read_one(&path)? {
                        found.push(e);
                    }
                } else {
                    stack.push(path);
                }
            }
        }
    }
    found.sort_by(|a, b| {
        (&a.group, &a.function, size_key(&a.value)).cmp(&(&b.group, &b.function, size_key(&b.value)))
    });
    Ok(found)
}

fn read_one(dir: &Path) -> Result<Option<Estimate>, String> {
    let read = |name: &str| -> Result<Option<Value>, String> {
        let path = dir.join(name);
        match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text).map(Some).map_err(|e| format!("{}: {e}", path.display())),
            Err(_) => Ok(None),
        }
    };
    let (Some(bench), Some(estimates)) = (read("benchmark.json")?, read("estimates.json")?) else {
        return Ok(None);
    };
    let text = |v: &Value, key: &str| v.get(key).and_then(Value::as_str).unwrap_or_default().to_owned();
    let Some(median_ns) = estimates.pointer("/median/point_estimate").and_then(Value::as_f64) else {
        return Ok(None);
    };
    Ok(Some(Estimate {
        group: text(&bench, "group_id"),
        function: text(&bench, "function_id"),
        value: text(&bench, "value_str"),
        median_ns,
        elements: bench.pointer("/throughput/Elements").and_then(Value::as_u64),
    }))
}

/// Orders sizes by magnitude: "10k" < "100k" < "300k", "1000" < "10000".
fn size_key(value: &str) -> (u64, String) {
    let (digits, scale) = match value.strip_suffix('k') {
        Some(d) => (d, 1_000),
        None => match value.strip_suffix('m') {
            Some(d) => (d, 1_000_000),
            None => (value, 1),
        },
    };
    (digits.parse::<u64>().map_or(u64::MAX, |n| n * scale), value.to_owned())
}

/// A time for people: ns, µs, ms or s with three significant figures.
pub fn format_time(ns: f64) -> String {
    let (v, unit) = if ns >= 1e9 {
        (ns / 1e9, "s")
    } else if ns >= 1e6 {
        (ns / 1e6, "ms")
    } else if ns >= 1e3 {
        (ns / 1e3, "µs")
    } else {
        (ns, "ns")
    };
    if v >= 100.0 {
        format!("{v:.0} {unit}")
    } else if v >= 10.0 {
        format!("{v:.1} {unit}")
    } else {
        format!("{v:.2} {unit}")
    }
}

/// A rate for people: elements per second with an SI prefix.
pub fn format_rate(per_second: f64) -> String {
    if per_second >= 1e6 {
        format!("{:.2} M/s", per_second / 1e6)
    } else if per_second >= 1e3 {
        format!("{:.1} k/s", per_second / 1e3)
    } else {
        format!("{per_second:.0} /s")
    }
}

fn cell(e: &Estimate) -> String {
    match e.elements {
        Some(n) if e.median_ns > 0.0 => {
            format!("{} ({})", format_time(e.median_ns), format_rate(n as f64 / e.median_ns * 1e9))
        }
        _ => format_time(e.median_ns),
    }
}

/// The markdown report of `estimates`.
pub fn render(estimates: &[Estimate], cores: usize) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Benchmarks\n");
    let _ = writeln!(
        out,
        "Written by `cargo xtask bench` from criterion's medians (`cargo bench -p accel-benches`), on a \
         {cores}-core machine. Times per batch; in brackets, elements (primitives built, queries or rays) \
         per second. These machines are shared and noisy: compare rows of one run, and see `accel bench` \
         for ratios on real scenes. In `build` and `query`, a column names the size of the terrain \
         mesh (10k, 100k, 300k triangles); TLAS rows use 1 000, 10 000 and 100 000 entity boxes. \
         `embree` rows (Embree 3.13.5, one thread, its defaults) appear when the suites ran with \
         `cargo xtask bench --embree`.\n"
    );
    let mut groups: BTreeMap<&str, Vec<&Estimate>> = BTreeMap::new();
    for e in estimates {
        groups.entry(&e.group).or_default().push(e);
    }
    for (group, list) in groups {
        let _ = writeln!(out, "## {group}\n");
        if group.starts_with("vs_obvhs") {
            vs_table(&mut out, &list);
        } else {
            pivot_table(&mut out, &list);
        }
        out.push('\n');
    }
    out
}

fn pivot_table(out: &mut String, list: &[&Estimate]) {
    let mut values: Vec<&str> = Vec::new();
    for e in list {
        if !values.contains(&e.value.as_str()) {
            values.push(&e.value);
        }
    }
    values.sort_by_key(|v| size_key(v));
    let mut rows: Vec<&str> = Vec::new();
    for e in list {
        if !rows.contains(&e.function.as_str()) {
            rows.push(&e.function);
        }
    }
    let header: Vec<String> =
        values.iter().map(|v| if v.is_empty() { "time".to_owned() } else { v.to_string() }).collect();
    let _ = writeln!(out, "| benchmark | {} |", header.join(" | "));
    let _ = writeln!(out, "|---|{}", "---|".repeat(values.len()));
    for row in rows {
        let cells: Vec<String> = values
            .iter()
            .map(|v| {
                list.iter().find(|e| e.function == row && e.value == *v).map_or_else(String::new, |e| cell(e))
            })
            .collect();
        let _ = writeln!(out, "| {row} | {} |", cells.join(" | "));
    }
}

/// Engines side by side: each time, and its ratio to accel's in the same query (the part
/// of the function name before `/`, or the whole group for builds).
fn vs_table(out: &mut String, list: &[&Estimate]) {
    let query = |e: &Estimate| e.function.split_once('/').map_or(String::new(), |(q, _)| q.to_owned());
    let is_accel = |e: &Estimate| e.function.split('/').next_back().is_some_and(|f| f.starts_with("accel"));
    let _ = writeln!(out, "| benchmark | median | time / accel's |");
    let _ = writeln!(out, "|---|---|---|");
    for e in list {
        let reference = list.iter().find(|r| {
            query(r) == query(e)
                && is_accel(r)
                && (r.function.ends_with("accel") || r.function.ends_with("accel_sah"))
        });
        let ratio = reference.map_or_else(String::new, |r| format!("{:.2}", e.median_ns / r.median_ns));
        let _ = writeln!(out, "| {} | {} | {ratio} |", e.function, cell(e));
    }
}

/// Where criterion keeps its results.
pub fn criterion_dir() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target"));
    target.join("criterion")
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn write(dir: &Path, group: &str, function: &str, value: &str, median: f64, elements: Option<u64>) {
        let d = dir.join(group).join(function.replace('/', "_")).join(value).join("new");
        std::fs::create_dir_all(&d).unwrap();
        let throughput = elements.map_or(Value::Null, |n| serde_json::json!({ "Elements": n }));
        let bench = serde_json::json!({ "group_id": group, "function_id": function, "value_str": value, "throughput": throughput });
        std::fs::write(d.join("benchmark.json"), bench.to_string()).unwrap();
        let est = serde_json::json!({ "median": { "point_estimate": median }, "mean": { "point_estimate": median * 1.1 } });
        std::fs::write(d.join("estimates.json"), est.to_string()).unwrap();
    }

    #[test]
    fn estimates_become_tables_with_sizes_in_order_and_ratios() {
        let dir = std::env::temp_dir().join(format!("xtask-bench-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        write(&dir, "build", "blas_sah", "100k", 2.5e7, Some(100_352));
        write(&dir, "build", "blas_sah", "10k", 2.0e6, Some(10_368));
        write(&dir, "build", "blas_sah", "300k", 9.0e7, Some(301_088));
        write(&dir, "vs_obvhs_trace", "closest/accel", "", 3.0e6, Some(10_000));
        write(&dir, "vs_obvhs_trace", "closest/obvhs_bvh2", "", 4.5e6, Some(10_000));
        std::fs::create_dir_all(dir.join("report")).unwrap();
        let estimates = read_estimates(&dir, None).unwrap();
        assert_eq!(estimates.len(), 5);
        let later = SystemTime::now() + std::time::Duration::from_secs(3600);
        assert!(read_estimates(&dir, Some(later)).unwrap().is_empty(), "old results are left out");
        let md = render(&estimates, 2);
        assert!(md.contains("| benchmark | 10k | 100k | 300k |"), "{md}");
        assert!(
            md.contains("| blas_sah | 2.00 ms (5.18 M/s) | 25.0 ms (4.01 M/s) | 90.0 ms (3.35 M/s) |"),
            "{md}"
        );
        assert!(md.contains("| closest/obvhs_bvh2 | 4.50 ms (2.22 M/s) | 1.50 |"), "{md}");
        assert!(md.contains("| closest/accel | 3.00 ms (3.33 M/s) | 1.00 |"), "{md}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn times_read_well() {
        assert_eq!(format_time(950.0), "950 ns");
        assert_eq!(format_time(12_345.0), "12.3 µs");
        assert_eq!(format_time(2.5e9), "2.50 s");
        assert_eq!(format_rate(2.5e6), "2.50 M/s");
        assert_eq!(format_rate(1_250.0), "1.2 k/s");
        assert_eq!(format_rate(12.0), "12 /s");
    }
}
