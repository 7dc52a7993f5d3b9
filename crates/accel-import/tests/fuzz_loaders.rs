//! A bounded, seeded mutation fuzzer for the OBJ and glTF loaders that runs in CI: valid
//! seed files are corrupted (bytes flipped, spans deleted, duplicated or truncated, digits
//! replaced, random bytes inserted) and loaded; every outcome must be a load or a typed
//! error. A panic that escaped the loader would fail the test; panics that the loader's
//! guard contained are counted and printed, since each is a bug in a parser to report.
//!
//! The glTF seeds include one whose buffer lives in a file beside it, and one mutation puts
//! a hostile URI in place of a buffer's (absolute paths, `..` plain and percent-encoded,
//! other schemes, devices): a file that only had its URI changed that way must be refused
//! as such, never loaded.
//!
//! `ACCEL_FUZZ_SECONDS` (default 3 per format) runs it longer.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

use accel_core::generate::SplitMix64;
use accel_import::{Format, ImportError};
use std::path::Path;
use std::time::{Duration, Instant};

/// URIs that lead out of the scene's folder or to no regular file.
const HOSTILE_URIS: [&str; 9] = [
    "/etc/passwd",
    "../../../../../../etc/passwd",
    "%2e%2e/%2e%2e/%2e%2e/etc/passwd",
    "..%2f..%2f..%2fCargo.toml",
    "/dev/zero",
    "/proc/self/environ",
    "file:///etc/passwd",
    "..\\..\\Cargo.toml",
    "sub/../../Cargo.toml",
];

/// `seed` with its first buffer URI (if it has one) replaced by a hostile one.
fn with_hostile_uri(rng: &mut SplitMix64, seed: &[u8]) -> Option<Vec<u8>> {
    let text = std::str::from_utf8(seed).ok()?;
    let key = "\"uri\": \"";
    let start = text.find(key)? + key.len();
    let end = start + text[start..].find('"')?;
    let uri = HOSTILE_URIS[(rng.next_u64() % HOSTILE_URIS.len() as u64) as usize].replace('\\', "\\\\");
    Some(format!("{}{uri}{}", &text[..start], &text[end..]).into_bytes())
}

fn mutate(rng: &mut SplitMix64, seed: &[u8]) -> Vec<u8> {
    let mut data = seed.to_vec();
    if rng.next_u64().is_multiple_of(8)
        && let Some(hostile) = with_hostile_uri(rng, seed)
    {
        data = hostile;
    }
    let edits = 1 + (rng.next_u64() % 8) as usize;
    for _ in 0..edits {
        let len = data.len().max(1);
        let at = (rng.next_u64() as usize) % len;
        match rng.next_u64() % 7 {
            0 => {
                if let Some(b) = data.get_mut(at) {
                    *b ^= 1 << (rng.next_u64() % 8);
                }
            }
            1 => {
                let end = (at + 1 + (rng.next_u64() % 64) as usize).min(data.len());
                data.drain(at.min(data.len())..end);
            }
            2 => data.truncate(at),
            3 => {
                let end = (at + 1 + (rng.next_u64() % 64) as usize).min(data.len());
                let span: Vec<u8> = data[at.min(data.len())..end].to_vec();
                let to = (rng.next_u64() as usize) % (data.len() + 1);
                data.splice(to..to, span);
            }
            4 => {
                let junk: Vec<u8> = (0..1 + rng.next_u64() % 16).map(|_| rng.next_u64() as u8).collect();
                let to = at.min(data.len());
                data.splice(to..to, junk);
            }
            5 => {
                // Replace a digit with a large or odd number: counts, offsets, indices.
                if let Some(pos) = data.iter().skip(at).position(u8::is_ascii_digit) {
                    let pos = at + pos;
                    let replacement: &[u8] = match rng.next_u64() % 5 {
                        0 => b"4294967295",
                        1 => b"-1",
                        2 => b"99999999999999999999",
                        3 => b"0",
                        _ => b"1e39",
                    };
                    data.splice(pos..pos + 1, replacement.iter().copied());
                }
            }
            _ => {
                if let Some(b) = data.get_mut(at) {
                    *b = rng.next_u64() as u8;
                }
            }
        }
    }
    data
}

struct Tally {
    runs: usize,
    refused_uris: usize,
    loaded: usize,
    errors: usize,
    contained: Vec<String>,
}

fn fuzz(name: &str, seeds: &[(&str, Format)], seconds: f64, seed: u64) -> Tally {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corrupt");
    let seeds: Vec<(Vec<u8>, Format, std::path::PathBuf)> = seeds
        .iter()
        .map(|(f, fmt)| (std::fs::read(dir.join(f)).unwrap(), *fmt, dir.join(format!("fuzzed-{f}"))))
        .collect();
    let mut rng = SplitMix64::new(seed);
    let mut t = Tally { runs: 0, loaded: 0, errors: 0, contained: Vec::new(), refused_uris: 0 };
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs_f64(seconds) {
        let (bytes, format, path) = &seeds[t.runs % seeds.len()];
        t.runs += 1;
        // Every fourth run of a seed with a URI: only the URI changed, which must be refused.
        if t.runs.is_multiple_of(4)
            && let Some(input) = with_hostile_uri(&mut rng, bytes)
        {
            match accel_import::load_bytes(path, &input, *format) {
                Err(ImportError::UriRefused { .. }) => t.refused_uris += 1,
                other => {
                    panic!("a hostile URI was not refused: {other:?}\n{}", String::from_utf8_lossy(&input))
                }
            }
            continue;
        }
        let input = mutate(&mut rng, bytes);
        match accel_import::load_bytes(path, &input, *format) {
            Ok(_) => t.loaded += 1,
            Err(ImportError::Panicked { message, .. }) => {
                if !t.contained.contains(&message) {
                    t.contained.push(message);
                }
            }
            Err(e) => {
                let line = e.to_string();
                assert!(
                    !line.contains('\n') && line.starts_with(&*path.to_string_lossy()),
                    "bad error line: {line}"
                );
                t.errors += 1;
            }
        }
    }
    eprintln!(
        "{name}: {} runs in {seconds} s: {} loaded, {} typed errors, {} hostile URIs refused, {} distinct contained parser panics {:?}",
        t.runs,
        t.loaded,
        t.errors,
        t.refused_uris,
        t.contained.len(),
        t.contained
    );
    t
}

fn seconds() -> f64 {
    std::env::var("ACCEL_FUZZ_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(3.0)
}

#[test]
fn fuzzed_obj_files_never_panic() {
    let seeds = [
        ("short_faces.obj", Format::Obj),
        ("negative_indices.obj", Format::Obj),
        ("huge_coordinates.obj", Format::Obj),
        ("nan_vertices.obj", Format::Obj),
    ];
    let t = fuzz("OBJ", &seeds, seconds(), 1);
    assert!(t.runs > 100 && t.loaded > 0 && t.errors > 0);
    assert!(t.contained.is_empty(), "the OBJ reader panicked inside the guard: {:?}", t.contained);
}

#[test]
fn fuzzed_gltf_files_never_panic() {
    let seeds = [
        ("valid_triangle.gltf", Format::Gltf),
        ("valid_triangle.glb", Format::Gltf),
        ("short_strip.gltf", Format::Gltf),
        ("external_buffer.gltf", Format::Gltf),
    ];
    let t = fuzz("glTF", &seeds, seconds(), 2);
    assert!(t.runs > 100 && t.loaded > 0 && t.errors > 0 && t.refused_uris > 0);
    // Every panic the fuzzer found in the gltf crate (unchecked GLB header arithmetic, an
    // unchecked accessor index in its validation, reader assertions on accessor kinds and
    // zero counts) is now checked before gltf sees the data; tests/corrupt holds one file
    // per finding. The guard would still contain a new one — this makes it a failure.
    assert!(t.contained.is_empty(), "the gltf crate panicked inside the guard: {:?}", t.contained);
}
