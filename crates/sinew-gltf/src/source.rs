//! Reading the bytes of a model safely: the GLB container, `.gltf` JSON, buffer URIs (data URIs
//! and files beside the model), with size limits. Nothing here trusts a length it has not checked.

use std::io::Read;
use std::path::{Component, Path, PathBuf};

use crate::error::{ErrorKind, GltfError, Result};

/// Limits applied while loading, so a hostile or broken file cannot make the loader allocate
/// without bound.
#[derive(Debug, Clone, Copy)]
pub struct LoadOptions {
    /// Largest main file (`.gltf` or `.glb`) accepted, in bytes.
    pub max_file_bytes: u64,
    /// Largest single buffer (file or decoded data URI) accepted, in bytes.
    pub max_buffer_bytes: u64,
    /// Largest sum of all buffers, in bytes.
    pub max_total_bytes: u64,
    /// Budget on the bytes decoded from all accessors together (the resource limit: an
    /// [`crate::ErrorKind::Limit`] error once exceeded). The default is a quarter of the
    /// machine's memory, clamped to 256 MiB..=4 GiB (1 GiB where it cannot be read).
    pub max_decoded_bytes: u64,
    /// Deepest node hierarchy accepted (a root has depth 1). Deeper chains are an error, so no
    /// later walk over the hierarchy can be made to run out of stack or time.
    pub max_depth: usize,
}

/// A quarter of the machine's memory, clamped to 256 MiB..=4 GiB; 1 GiB if unknown.
fn default_decoded_budget() -> u64 {
    let total = std::fs::read_to_string("/proc/meminfo").ok().and_then(|m| {
        m.lines()
            .find_map(|l| l.strip_prefix("MemTotal:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
            .map(|kb| kb * 1024)
    });
    total.map_or(1 << 30, |t| (t / 4).clamp(256 << 20, 4 << 30))
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            max_file_bytes: 512 << 20,
            max_buffer_bytes: 512 << 20,
            max_total_bytes: 1 << 30,
            max_decoded_bytes: default_decoded_budget(),
            max_depth: 4096,
        }
    }
}

const GLB_MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// The two parts of a model file: its JSON text and, for GLB, the embedded BIN chunk.
pub(crate) struct Container<'a> {
    pub json: &'a [u8],
    pub bin: Option<&'a [u8]>,
    /// Repairs made while splitting (reported as model warnings).
    pub warnings: Vec<String>,
}

fn u32_at(data: &[u8], at: usize) -> Option<u32> {
    let b = data.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// Splits `data` into JSON and BIN. Data not starting with the GLB magic is taken as JSON.
pub(crate) fn split_container(data: &[u8]) -> Result<Container<'_>> {
    if data.len() < 4 || &data[..4] != GLB_MAGIC {
        return Ok(Container {
            json: data,
            bin: None,
            warnings: Vec::new(),
        });
    }
    let ctx = "glb header";
    let err = |m: String| GltfError::new(ErrorKind::Container, ctx, m);
    if data.len() < 12 {
        return Err(err(format!(
            "file is {} bytes, shorter than the 12-byte header",
            data.len()
        )));
    }
    let version = u32_at(data, 4).unwrap_or(0);
    if version != 2 {
        return Err(err(format!("version {version}, only 2 is supported")));
    }
    let total = u32_at(data, 8).unwrap_or(0) as usize;
    if total > data.len() {
        return Err(err(format!(
            "declared length {total} exceeds the file's {} bytes (truncated file?)",
            data.len()
        )));
    }
    if total < 12 {
        return Err(err(format!(
            "declared length {total} is shorter than the header"
        )));
    }
    let mut warnings = Vec::new();
    if total < data.len() {
        warnings.push(format!(
            "glb header: declared length {total} is shorter than the file's {} bytes; trailing bytes ignored",
            data.len()
        ));
    }
    let data = &data[..total];
    let mut at = 12usize;
    let mut json = None;
    let mut bin = None;
    let mut index = 0usize;
    while at < data.len() {
        let cctx = format!("glb chunk {index}");
        let cerr = |m: String| GltfError::new(ErrorKind::Container, cctx.clone(), m);
        let (Some(len), Some(kind)) = (u32_at(data, at), u32_at(data, at + 4)) else {
            return Err(cerr(format!(
                "chunk header at byte {at} runs past the end of the file ({} bytes)",
                data.len()
            )));
        };
        let start = at + 8;
        let end = start
            .checked_add(len as usize)
            .filter(|&e| e <= data.len())
            .ok_or_else(|| {
                cerr(format!(
                    "chunk length {len} at byte {at} runs past the end of the file ({} bytes)",
                    data.len()
                ))
            })?;
        let body = &data[start..end];
        if len % 4 != 0 {
            // GLB_CHUNK_LENGTH_UNALIGNED: read the chunk as declared, skip to the next boundary.
            warnings.push(format!(
                "glb chunk {index}: length {len} is not a multiple of 4 (GLB_CHUNK_LENGTH_UNALIGNED); read as declared"
            ));
        }
        match (index, kind) {
            (0, CHUNK_JSON) => json = Some(body),
            (0, _) => {
                return Err(cerr(format!(
                    "first chunk has type {kind:#010x}, expected JSON"
                )));
            }
            (1, CHUNK_BIN) => bin = Some(body),
            (_, CHUNK_JSON) => return Err(cerr("a second JSON chunk".into())),
            (_, CHUNK_BIN) => return Err(cerr("BIN chunk is not the second chunk".into())),
            _ => tracing::debug!(kind, "glb: unknown chunk skipped"),
        }
        // Chunks are 4-byte aligned; tolerate a missing final padding.
        at = end.div_ceil(4) * 4;
        index += 1;
    }
    let json = json.ok_or_else(|| err("no JSON chunk".into()))?;
    Ok(Container {
        json,
        bin,
        warnings,
    })
}

/// Reads a whole file, refusing files larger than `limit` bytes.
pub(crate) fn read_limited(path: &Path, limit: u64, context: &str) -> Result<Vec<u8>> {
    let io = |e: std::io::Error| {
        GltfError::new(
            ErrorKind::Io,
            context,
            format!("cannot read {}: {e}", path.display()),
        )
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(GltfError::new(
            ErrorKind::Io,
            context,
            format!("{} is not a regular file", path.display()),
        ));
    }
    let len = meta.len();
    if len > limit {
        return Err(GltfError::new(
            ErrorKind::Limit,
            context,
            format!(
                "{} is {len} bytes, over the limit of {limit}",
                path.display()
            ),
        ));
    }
    let mut out = Vec::with_capacity(len as usize);
    file.take(limit + 1).read_to_end(&mut out).map_err(io)?;
    if out.len() as u64 > limit {
        return Err(GltfError::new(
            ErrorKind::Limit,
            context,
            format!("{} grew past the limit of {limit} bytes", path.display()),
        ));
    }
    Ok(out)
}

/// Reads a buffer file that [`resolve_relative_uri`] found: it must, after resolving symbolic
/// links, still lie inside `base` and be a regular file (not a device such as `/dev/zero`, a
/// FIFO or a folder); at most `limit` bytes are read, so a file longer than the buffer's
/// `byteLength` is cut there and never allocated whole.
pub(crate) fn read_confined(
    base: &Path,
    path: &Path,
    limit: u64,
    context: &str,
) -> Result<Vec<u8>> {
    let io = |e: std::io::Error| {
        GltfError::new(
            ErrorKind::Io,
            context,
            format!("cannot read {}: {e}", path.display()),
        )
    };
    let canon_base = base.canonicalize().map_err(io)?;
    let canon = path.canonicalize().map_err(io)?;
    if !canon.starts_with(&canon_base) {
        return Err(GltfError::new(
            ErrorKind::Uri,
            context,
            format!(
                "{} resolves (through a link) to {}, outside the model's folder",
                path.display(),
                canon.display()
            ),
        ));
    }
    let meta = std::fs::metadata(&canon).map_err(io)?;
    if !meta.is_file() {
        return Err(GltfError::new(
            ErrorKind::Uri,
            context,
            format!("{} is not a regular file", path.display()),
        ));
    }
    let file = std::fs::File::open(&canon).map_err(io)?;
    let cap = meta.len().min(limit);
    let mut out = Vec::with_capacity(usize::try_from(cap).unwrap_or(0));
    file.take(limit).read_to_end(&mut out).map_err(io)?;
    if meta.len() > limit {
        tracing::debug!(
            file = %path.display(),
            len = meta.len(),
            limit,
            "buffer file longer than byteLength; only byteLength bytes read"
        );
    }
    Ok(out)
}

/// Where the external files of a model (buffer and image URIs that are not data URIs) come
/// from. Every URI is validated by [`resolve_relative_uri`] first, whichever the source.
#[derive(Clone, Copy)]
pub(crate) enum External<'a> {
    /// Loaded from memory: external URIs are refused.
    Refused,
    /// Files beside the model, confined to this folder ([`read_confined`]).
    Dir(&'a Path),
    /// Bytes the caller hands over, asked for by the URI's relative path ([`relative_key`]).
    Provided(&'a dyn Fn(&str) -> Option<Vec<u8>>),
}

impl<'a> From<Option<&'a Path>> for External<'a> {
    fn from(base: Option<&'a Path>) -> Self {
        base.map_or(External::Refused, External::Dir)
    }
}

impl External<'_> {
    /// The bytes of external `uri` (not a data URI), at most `limit` of them (a longer file
    /// is cut there, as [`read_confined`] does).
    pub(crate) fn read(&self, uri: &str, limit: u64, context: &str) -> Result<Vec<u8>> {
        match *self {
            External::Refused => Err(GltfError::new(
                ErrorKind::Uri,
                context,
                format!("external URI {uri:?} but the model was loaded from memory"),
            )),
            External::Dir(base) => {
                let p = resolve_relative_uri(base, uri, context)?;
                read_confined(base, &p, limit, context)
            }
            External::Provided(get) => {
                let key = relative_key(uri, context)?;
                let mut data = get(&key).ok_or_else(|| {
                    GltfError::new(
                        ErrorKind::Io,
                        context,
                        format!("external file {key:?} (URI {uri:?}) was not provided"),
                    )
                })?;
                data.truncate(usize::try_from(limit).unwrap_or(usize::MAX));
                Ok(data)
            }
        }
    }
}

/// A relative URI as the path it names inside the model's folder: `%XX` decoded, `.` and `..`
/// resolved, `/`-separated (`"tex/a%20b.png"` → `"tex/a b.png"`). Refused like
/// [`resolve_relative_uri`] refuses it.
pub(crate) fn relative_key(uri: &str, context: &str) -> Result<String> {
    let rel = resolve_relative_uri(Path::new(""), uri, context)?;
    let parts: Vec<&str> = rel
        .components()
        .filter_map(|c| match c {
            Component::Normal(p) => p.to_str(),
            _ => None,
        })
        .collect();
    Ok(parts.join("/"))
}

/// An external file a model names (a buffer or image URI that is not a data URI), for callers
/// that read files themselves and hand them to [`crate::from_slice_with_resources`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ExternalFile {
    /// `"buffer"` or `"image"`.
    pub object: &'static str,
    /// Index of the buffer or image.
    pub index: usize,
    /// The URI as written in the file.
    pub uri: String,
    /// The path it names relative to the model's folder (decoded, `/`-separated, never
    /// leaving the folder): the key [`crate::from_slice_with_resources`] asks for.
    pub path: String,
}

/// The external files of a `.gltf` / `.glb` (`bytes`), buffers first, in index order, without
/// repeating a path. URIs that are refused (absolute, a scheme, escaping the folder) are left
/// out: loading reports them (a buffer as an error, an image as a warning).
///
/// # Errors
/// A malformed GLB container or JSON that does not parse, as a [`GltfError`].
pub fn external_files(bytes: &[u8]) -> Result<Vec<ExternalFile>> {
    let container = split_container(bytes)?;
    let root: serde_json::Value = serde_json::from_slice(container.json)
        .map_err(|e| GltfError::new(ErrorKind::Json, "json", e.to_string()))?;
    let mut out: Vec<ExternalFile> = Vec::new();
    for object in ["buffer", "image"] {
        let key = if object == "buffer" {
            "buffers"
        } else {
            "images"
        };
        let Some(list) = root.get(key).and_then(serde_json::Value::as_array) else {
            continue;
        };
        for (index, item) in list.iter().enumerate() {
            let Some(uri) = item.get("uri").and_then(serde_json::Value::as_str) else {
                continue;
            };
            if uri.starts_with("data:") {
                continue;
            }
            let Ok(path) = relative_key(uri, object) else {
                continue;
            };
            if out.iter().all(|f| f.path != path) {
                out.push(ExternalFile {
                    object,
                    index,
                    uri: uri.to_owned(),
                    path,
                });
            }
        }
    }
    Ok(out)
}

/// Decodes `%XX` escapes of a URI path.
fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b.get(i + 1..i + 3)?;
            if !hex.iter().all(u8::is_ascii_hexdigit) {
                return None;
            }
            out.push(u8::from_str_radix(std::str::from_utf8(hex).ok()?, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// Resolves a relative URI against `base`, refusing absolute URIs, schemes and `..` escapes.
pub(crate) fn resolve_relative_uri(base: &Path, uri: &str, context: &str) -> Result<PathBuf> {
    let err = |m: String| GltfError::new(ErrorKind::Uri, context, m);
    let decoded = percent_decode(uri).ok_or_else(|| err(format!("malformed URI {uri:?}")))?;
    if decoded.is_empty() {
        return Err(err("empty URI".into()));
    }
    if decoded.contains('\0') {
        return Err(err(format!("URI {uri:?} contains a NUL byte")));
    }
    if decoded.starts_with('/') || decoded.starts_with('\\') || decoded.contains(':') {
        return Err(err(format!(
            "URI {uri:?} is absolute or has a scheme; only relative paths and data URIs are allowed"
        )));
    }
    let mut depth = 0i32;
    let mut rel = PathBuf::new();
    for part in decoded.split(['/', '\\']) {
        match part {
            "" | "." => {}
            ".." => {
                depth -= 1;
                if depth < 0 {
                    return Err(err(format!("URI {uri:?} escapes the model's folder")));
                }
                rel.pop();
            }
            p => {
                depth += 1;
                rel.push(p);
            }
        }
    }
    if rel.components().any(|c| !matches!(c, Component::Normal(_))) {
        return Err(err(format!("URI {uri:?} is not a plain relative path")));
    }
    Ok(base.join(rel))
}

/// Decodes standard base64 (with optional `=` padding, no whitespace).
pub(crate) fn base64_decode(s: &str) -> Option<Vec<u8>> {
    fn val(c: u8) -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            _ => return None,
        } as u32)
    }
    let s = s.trim_end_matches('=').as_bytes();
    if s.len() % 4 == 1 {
        return None;
    }
    let mut out = Vec::with_capacity(s.len() / 4 * 3 + 2);
    for chunk in s.chunks(4) {
        let mut acc = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            acc |= val(c)? << (18 - 6 * i);
        }
        let n = chunk.len() - 1;
        let bytes = acc.to_be_bytes();
        out.extend_from_slice(&bytes[1..1 + n]);
    }
    Some(out)
}

/// Decodes a `data:` URI; `None` if `uri` is not a data URI.
pub(crate) fn data_uri(uri: &str, context: &str) -> Option<Result<Vec<u8>>> {
    let rest = uri.strip_prefix("data:")?;
    let err = |m: &str| GltfError::new(ErrorKind::Uri, context, m.to_owned());
    let Some((header, payload)) = rest.split_once(',') else {
        return Some(Err(err("data URI without a comma")));
    };
    if !header.ends_with(";base64") {
        return Some(Err(err("data URI is not base64")));
    }
    Some(base64_decode(payload).ok_or_else(|| err("data URI has invalid base64")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_values() {
        assert_eq!(base64_decode("TWFu").as_deref(), Some(&b"Man"[..]));
        assert_eq!(base64_decode("TWE=").as_deref(), Some(&b"Ma"[..]));
        assert_eq!(base64_decode("TQ==").as_deref(), Some(&b"M"[..]));
        assert_eq!(base64_decode("").as_deref(), Some(&b""[..]));
        assert!(base64_decode("T").is_none());
        assert!(base64_decode("T*==").is_none());
    }

    #[test]
    fn uris_are_confined() {
        let base = Path::new("/m");
        assert_eq!(
            resolve_relative_uri(base, "a%20b.bin", "b").unwrap(),
            Path::new("/m/a b.bin")
        );
        assert_eq!(
            resolve_relative_uri(base, "x/../y.bin", "b").unwrap(),
            Path::new("/m/y.bin")
        );
        for bad in [
            "../y.bin",
            "x/../../y.bin",
            "/etc/passwd",
            "http://e/x.bin",
            "C:\\x.bin",
            "",
        ] {
            let e = resolve_relative_uri(base, bad, "buffer 0").unwrap_err();
            assert_eq!(e.kind, ErrorKind::Uri, "{bad}");
        }
    }

    #[test]
    fn relative_keys_are_normalised_and_confined() {
        assert_eq!(relative_key("a%20b.bin", "b").unwrap(), "a b.bin");
        assert_eq!(relative_key("./x/../tex/c.png", "i").unwrap(), "tex/c.png");
        assert_eq!(relative_key("x\\y.bin", "b").unwrap(), "x/y.bin");
        for bad in ["../y.bin", "/etc/passwd", "http://e/x.bin", "", "a%zz.bin"] {
            assert_eq!(
                relative_key(bad, "b").unwrap_err().kind,
                ErrorKind::Uri,
                "{bad}"
            );
        }
    }

    #[test]
    fn provided_bytes_are_cut_at_the_limit_and_missing_ones_named() {
        let get = |k: &str| (k == "m.bin").then(|| vec![1u8, 2, 3, 4]);
        let ext = External::Provided(&get);
        assert_eq!(ext.read("./m.bin", 3, "buffer 0").unwrap(), [1, 2, 3]);
        let e = ext.read("n.bin", 3, "buffer 1").unwrap_err();
        assert_eq!(e.kind, ErrorKind::Io);
        assert!(e.to_string().contains("n.bin"), "{e}");
        let e = ext.read("../m.bin", 3, "buffer 2").unwrap_err();
        assert_eq!(e.kind, ErrorKind::Uri);
        let e = External::Refused.read("m.bin", 3, "buffer 3").unwrap_err();
        assert_eq!(e.kind, ErrorKind::Uri);
    }

    #[test]
    fn external_files_lists_buffers_then_images_once() {
        let json = br#"{"asset":{"version":"2.0"},
            "buffers":[{"byteLength":4,"uri":"m.bin"},{"byteLength":4,"uri":"data:application/octet-stream;base64,AAAAAA=="},
                       {"byteLength":4,"uri":"../out.bin"},{"byteLength":4,"uri":"./m.bin"}],
            "images":[{"uri":"tex/a%20b.png"},{"bufferView":0,"mimeType":"image/png"}]}"#;
        let files = external_files(json).unwrap();
        assert_eq!(
            files,
            [
                ExternalFile {
                    object: "buffer",
                    index: 0,
                    uri: "m.bin".into(),
                    path: "m.bin".into()
                },
                ExternalFile {
                    object: "image",
                    index: 0,
                    uri: "tex/a%20b.png".into(),
                    path: "tex/a b.png".into()
                },
            ]
        );
        assert_eq!(external_files(b"{").unwrap_err().kind, ErrorKind::Json);
    }

    #[test]
    fn glb_lengths_are_checked() {
        assert!(split_container(b"glTF\x02\0\0\0").is_err());
        let mut g = b"glTF\x02\0\0\0\x14\0\0\0".to_vec();
        g.extend_from_slice(&100u32.to_le_bytes());
        g.extend_from_slice(&CHUNK_JSON.to_le_bytes());
        assert!(split_container(&g).is_err());
    }
}
