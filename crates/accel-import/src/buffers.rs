//! Resolving a glTF's buffers ourselves (the `gltf` crate's importer would also decode
//! images, and fails when a texture file is absent): the GLB blob, base64 data URIs and
//! external files next to the glTF, each checked against its declared length.

use crate::ImportError;
use base64::Engine;
use std::path::Path;

/// Every buffer's bytes, by buffer index; each holds at least its declared length.
pub(crate) fn resolve(
    path: &Path,
    document: &gltf::Document,
    blob: Option<&[u8]>,
) -> Result<Vec<Vec<u8>>, ImportError> {
    document
        .buffers()
        .map(|buffer| {
            let data = match buffer.source() {
                gltf::buffer::Source::Bin => blob
                    .ok_or_else(|| {
                        ImportError::gltf(
                            path,
                            format!("buffer {} has no URI and there is no GLB binary chunk", buffer.index()),
                        )
                    })?
                    .to_vec(),
                gltf::buffer::Source::Uri(uri) => read_uri(path, uri).map_err(|message| {
                    ImportError::gltf(path, format!("buffer {}: {message}", buffer.index()))
                })?,
            };
            if data.len() < buffer.length() {
                return Err(ImportError::gltf(
                    path,
                    format!(
                        "buffer {} declares {} bytes but holds {}",
                        buffer.index(),
                        buffer.length(),
                        data.len()
                    ),
                ));
            }
            Ok(data)
        })
        .collect()
}

fn read_uri(gltf_path: &Path, uri: &str) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (header, payload) = rest.split_once(',').ok_or("malformed data URI")?;
        if !header.ends_with(";base64") {
            return Err("data URI is not base64".into());
        }
        return base64::engine::general_purpose::STANDARD
            .decode(payload)
            .map_err(|e| format!("bad base64: {e}"));
    }
    if uri.contains("://") {
        return Err(format!("unsupported URI scheme in '{uri}'"));
    }
    let relative = percent_decode(uri);
    let file = gltf_path.parent().unwrap_or(Path::new(".")).join(&relative);
    std::fs::read(&file).map_err(|e| format!("{}: {e}", file.display()))
}

/// Decodes `%XX` escapes (URIs in glTF are percent-encoded); malformed escapes stay as is.
fn percent_decode(s: &str) -> String {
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
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_decoding() {
        assert_eq!(percent_decode("a%20b%2Fc"), "a b/c");
        assert_eq!(percent_decode("bad%2"), "bad%2");
        assert_eq!(percent_decode("plain.bin"), "plain.bin");
    }

    #[test]
    fn data_uris() {
        assert_eq!(
            read_uri(Path::new("x.gltf"), "data:application/octet-stream;base64,AAEC").unwrap(),
            vec![0, 1, 2]
        );
        assert!(read_uri(Path::new("x.gltf"), "data:text/plain,hello").is_err());
        assert!(read_uri(Path::new("x.gltf"), "https://example.com/a.bin").is_err());
    }
}
