//! Where a glTF URI may point. A scene file reaches only its own `data:` URIs and files
//! inside its own folder (subfolders included): no other scheme, no absolute path, no `..`
//! that climbs out of the folder (written plainly or percent-encoded), and no symbolic
//! link that leads out of it. Everything else is refused before any file is opened.

use std::path::{Path, PathBuf};

/// What a URI names.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum UriTarget<'a> {
    /// A `data:` URI's base64 payload, not yet decoded.
    Base64(&'a str),
    /// A file inside the scene's folder: its canonical path.
    File(PathBuf),
}

/// Why a URI gives no bytes.
#[derive(Debug)]
pub(crate) enum UriError {
    /// It points where a scene may not reach, or is malformed: why.
    Refused(String),
    /// It names a file inside the folder that cannot be opened (missing, unreadable).
    Unreadable(PathBuf, std::io::Error),
}

impl From<&str> for UriError {
    fn from(reason: &str) -> Self {
        UriError::Refused(reason.to_owned())
    }
}

impl From<String> for UriError {
    fn from(reason: String) -> Self {
        UriError::Refused(reason)
    }
}

/// Resolves `uri`, found in the glTF file `gltf_path`, or says why it gives no bytes.
pub(crate) fn resolve<'a>(gltf_path: &Path, uri: &'a str) -> Result<UriTarget<'a>, UriError> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (header, payload) = rest.split_once(',').ok_or("malformed data URI (no ',')")?;
        if !header.ends_with(";base64") {
            return Err("data URI is not base64".into());
        }
        return Ok(UriTarget::Base64(payload));
    }
    if let Some(scheme) = scheme(uri) {
        return Err(
            format!("the '{scheme}:' scheme is not supported (only data: URIs and relative paths)").into()
        );
    }
    let decoded = percent_decode(uri)?;
    // Both separators, whatever the platform, so a Windows-style path is judged alike.
    if decoded.starts_with(['/', '\\']) {
        return Err("an absolute path; a scene reaches only files in its own folder".into());
    }
    let mut parts: Vec<&str> = Vec::new();
    for part in decoded.split(['/', '\\']) {
        match part {
            "" | "." => {}
            // A drive or stream name (`C:`, `a:b`): `join` would start a new path from it.
            _ if part.contains(':') => return Err("a ':' in a path component".into()),
            ".." => {
                if parts.pop().is_none() {
                    return Err("'..' leads out of the scene's folder".into());
                }
            }
            _ => parts.push(part),
        }
    }
    if parts.is_empty() {
        return Err("names no file".into());
    }
    let folder = match gltf_path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let joined = parts.iter().fold(folder.to_path_buf(), |path, part| path.join(part));
    let folder = folder.canonicalize().map_err(|e| UriError::Unreadable(folder.to_path_buf(), e))?;
    let file = joined.canonicalize().map_err(|e| UriError::Unreadable(joined.clone(), e))?;
    if !file.starts_with(&folder) {
        return Err(format!("{} leads out of the scene's folder (a symbolic link)", joined.display()).into());
    }
    Ok(UriTarget::File(file))
}

/// The scheme of an absolute URI (`scheme ":" …`, RFC 3986), if `uri` has one.
fn scheme(uri: &str) -> Option<&str> {
    let (head, _) = uri.split_once(':')?;
    let mut chars = head.chars();
    let first = chars.next()?;
    (first.is_ascii_alphabetic() && chars.all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c)))
        .then_some(head)
}

/// Decodes `%XX` escapes (URIs in glTF are percent-encoded); a malformed escape stays as
/// written. The result must be UTF-8 without NUL.
fn percent_decode(s: &str) -> Result<String, &'static str> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        if bytes[i] == b'%'
            && let (Some(h), Some(l)) =
                (bytes.get(i + 1).copied().and_then(hex), bytes.get(i + 2).copied().and_then(hex))
        {
            out.push((h * 16 + l) as u8);
            i += 3;
            continue;
        }
        out.push(bytes[i]);
        i += 1;
    }
    let text = String::from_utf8(out).map_err(|_| "the decoded path is not UTF-8")?;
    if text.contains('\0') { Err("the decoded path holds a NUL byte") } else { Ok(text) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use accel_core::generate::SplitMix64;

    /// A folder with `scene.gltf`, `a.bin`, `sub/b.bin`, and beside it `outside.bin`
    /// (and, on unix, a link `sub/escape.bin` to it).
    fn fixture(name: &str) -> (PathBuf, PathBuf) {
        let root = std::env::temp_dir().join(format!("accel-uri-{name}-{}", std::process::id()));
        let folder = root.join("scene");
        std::fs::create_dir_all(folder.join("sub")).unwrap();
        for f in ["scene.gltf", "a.bin", "sub/b.bin", "a b.bin"] {
            std::fs::write(folder.join(f), b"x").unwrap();
        }
        std::fs::write(root.join("outside.bin"), b"secret").unwrap();
        #[cfg(unix)]
        {
            let link = folder.join("sub/escape.bin");
            let _ = std::fs::remove_file(&link);
            std::os::unix::fs::symlink(root.join("outside.bin"), &link).unwrap();
        }
        (root, folder.join("scene.gltf"))
    }

    #[test]
    fn files_in_the_folder_resolve_and_everything_else_is_refused() {
        let (root, gltf) = fixture("cases");
        let inside = |uri: &str| match resolve(&gltf, uri) {
            Ok(UriTarget::File(p)) => p.ends_with(uri.replace("%20", " ").trim_start_matches("./")),
            other => panic!("{uri}: {other:?}"),
        };
        assert!(inside("a.bin"));
        assert!(inside("sub/b.bin"));
        assert!(inside("a%20b.bin"));
        assert!(inside("./a.bin"));
        assert_eq!(resolve(&gltf, "sub/../a.bin").ok(), resolve(&gltf, "a.bin").ok());
        assert_eq!(
            resolve(&gltf, "data:application/octet-stream;base64,AAEC").ok(),
            Some(UriTarget::Base64("AAEC"))
        );
        assert!(matches!(resolve(&gltf, "not_here.bin"), Err(UriError::Unreadable(..))));
        for hostile in [
            "/etc/passwd",
            "../outside.bin",
            "sub/../../outside.bin",
            "%2e%2e/outside.bin",
            "%2E%2E%2Foutside.bin",
            "..%5coutside.bin",
            "..\\outside.bin",
            "\\etc\\passwd",
            "%2fetc%2fpasswd",
            "file:///etc/passwd",
            "https://example.com/a.bin",
            "C:/Windows/win.ini",
            "C%3A/Windows/win.ini",
            "sub/c:x.bin",
            "data:text/plain,hello",
            "a.bin%00.png",
            "..",
            ".",
            "",
        ] {
            assert!(resolve(&gltf, hostile).is_err(), "{hostile} resolved");
        }
        #[cfg(unix)]
        assert!(
            matches!(resolve(&gltf, "sub/escape.bin"), Err(UriError::Refused(r)) if r.contains("symbolic link"))
        );
        let _ = std::fs::remove_dir_all(root);
    }

    /// Random URIs from path pieces, plain and percent-encoded: whatever resolves lies
    /// inside the folder.
    #[test]
    fn random_uris_never_resolve_outside_the_folder() {
        let (root, gltf) = fixture("random");
        let folder = gltf.parent().unwrap().canonicalize().unwrap();
        let pieces = [
            "..",
            ".",
            "/",
            "\\",
            "%2e",
            "%2E%2e",
            "%2f",
            "%5C",
            "sub",
            "a.bin",
            "b.bin",
            "outside.bin",
            "escape.bin",
            "%00",
            "file:",
            "//",
            "%",
            "%zz",
            "scene",
            "~",
        ];
        let mut rng = SplitMix64::new(5);
        let mut resolved = 0;
        for _ in 0..20_000 {
            let n = 1 + rng.next_u64() % 6;
            let uri: String =
                (0..n).map(|_| pieces[(rng.next_u64() % pieces.len() as u64) as usize]).collect();
            if let Ok(UriTarget::File(p)) = resolve(&gltf, &uri) {
                resolved += 1;
                assert!(p.starts_with(&folder), "{uri} → {}", p.display());
            }
        }
        assert!(resolved > 0, "some random URIs name files inside");
        let _ = std::fs::remove_dir_all(root);
    }

    #[test]
    fn percent_decoding() {
        assert_eq!(percent_decode("a%20b%2Fc").unwrap(), "a b/c");
        assert_eq!(percent_decode("bad%2").unwrap(), "bad%2");
        assert_eq!(percent_decode("plain.bin").unwrap(), "plain.bin");
        assert!(percent_decode("%ff%fe").is_err());
        assert!(percent_decode("a%00").is_err());
    }
}
