//! Reading a results directory of `islc verify` as untrusted input.
//!
//! `islc plot`, `simulate` and `query` read directories anyone may have written. Before the
//! parsers of [`crate::results`] touch anything, every name and file the manifest lists
//! is checked here:
//! - vehicle names are plain identifiers (they become file names: `plots/<vehicle>.png`), so a
//!   vehicle `../../x` can never make a figure land outside `--out`;
//! - tube and region files are plain `.npy` file names (no separator, no `..`, no leading dot)
//!   naming regular files inside the directory (not links, FIFOs or devices);
//! - every `.npy` header is parsed here and its shape must be the manifest's, with the file's
//!   length exactly header plus data: a header claiming a 4 PB shape is refused before the
//!   `.npy` reader could allocate for it;
//! - `manifest.json`, `report.json` and trajectory files are regular files of at most
//!   [`MAX_JSON_BYTES`].

use super::{self as output, Manifest, OutputError, Report};
use std::io::Read;
use std::path::Path;

/// The largest JSON file of a results directory accepted (a report of thousands of vehicles
/// is a few MB).
pub const MAX_JSON_BYTES: u64 = 256 * 1024 * 1024;
/// The largest `.npy` header accepted (numpy writes 128 bytes or so).
const MAX_NPY_HEADER: usize = 64 * 1024;

fn malformed(path: &Path, reason: impl Into<String>) -> OutputError {
    OutputError::Malformed { path: path.to_path_buf(), reason: reason.into() }
}

/// A name usable as one file-name component: letters, digits, `_`, `-`, not starting with `-`.
pub fn is_plain_name(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('-')
        && name.len() <= 200
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// A plain `.npy` file name inside the directory: one component, no leading dot.
pub fn is_plain_npy_file(file: &str) -> bool {
    file.strip_suffix(".npy").is_some_and(|stem| {
        !stem.is_empty()
            && !stem.starts_with('.')
            && stem.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
            && !stem.contains("..")
    })
}

/// `path` must be a regular file (not a link, FIFO, device or directory) of at most `limit`
/// bytes; returns its length. A missing file is `Ok(None)`.
pub fn regular_file(path: &Path, limit: u64) -> Result<Option<u64>, OutputError> {
    let md = match std::fs::symlink_metadata(path) {
        Ok(md) => md,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(OutputError::Read { path: path.to_path_buf(), source }),
    };
    if !md.file_type().is_file() {
        return Err(malformed(path, "not a regular file (a link, FIFO, device or directory is never read)"));
    }
    if md.len() > limit {
        return Err(malformed(path, format!("{} bytes, more than the limit of {limit}", md.len())));
    }
    Ok(Some(md.len()))
}

/// The shape a `.npy` header declares, checked: `<f4`, C order, and the file's length exactly
/// header plus `shape` × 4 bytes. Reads at most the header.
pub fn npy_shape(path: &Path, file_len: u64) -> Result<Vec<usize>, OutputError> {
    let mut f =
        std::fs::File::open(path).map_err(|source| OutputError::Read { path: path.to_path_buf(), source })?;
    let mut fixed = [0u8; 12];
    let short = |_| malformed(path, "shorter than an .npy header");
    f.read_exact(&mut fixed[..10]).map_err(short)?;
    if &fixed[..6] != b"\x93NUMPY" {
        return Err(malformed(path, "not an .npy file (bad magic bytes)"));
    }
    let (header_len, prefix) = match fixed[6] {
        1 => (u16::from_le_bytes([fixed[8], fixed[9]]) as usize, 10),
        2 | 3 => {
            f.read_exact(&mut fixed[10..12]).map_err(short)?;
            (u32::from_le_bytes([fixed[8], fixed[9], fixed[10], fixed[11]]) as usize, 12)
        }
        v => return Err(malformed(path, format!(".npy format version {v} is not supported"))),
    };
    if header_len > MAX_NPY_HEADER {
        return Err(malformed(path, format!(".npy header of {header_len} bytes is too long")));
    }
    let mut header = vec![0u8; header_len];
    f.read_exact(&mut header).map_err(short)?;
    let header = String::from_utf8_lossy(&header);
    let field =
        |name: &str| header.find(&format!("'{name}'")).map(|i| header[i + name.len() + 2..].trim_start());
    let descr = field("descr").and_then(|r| r.strip_prefix(':')).map(str::trim_start);
    if !descr.is_some_and(|d| d.starts_with("'<f4'")) {
        return Err(malformed(path, "the .npy data type is not little-endian f32 ('<f4')"));
    }
    let fortran = field("fortran_order").and_then(|r| r.strip_prefix(':')).map(str::trim_start);
    if !fortran.is_some_and(|o| o.starts_with("False")) {
        return Err(malformed(path, "the .npy array is not in C order"));
    }
    let tuple = field("shape")
        .and_then(|r| r.strip_prefix(':'))
        .map(str::trim_start)
        .and_then(|r| r.strip_prefix('('))
        .and_then(|r| r.split_once(')'))
        .map(|(inside, _)| inside)
        .ok_or_else(|| malformed(path, "the .npy header has no shape"))?;
    let shape: Vec<usize> = tuple
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| malformed(path, format!("bad .npy shape ({tuple})")))?;
    let data = shape.iter().try_fold(4u64, |acc, &n| acc.checked_mul(n as u64));
    let expected = data.and_then(|d| d.checked_add((prefix + header_len) as u64));
    if expected != Some(file_len) {
        return Err(malformed(
            path,
            format!(
                "the .npy header declares shape {shape:?}, which does not match the file's {file_len} bytes"
            ),
        ));
    }
    Ok(shape)
}

fn check_npy(dir: &Path, file: &str, shape: &[usize]) -> Result<(), OutputError> {
    let path = dir.join(file);
    if !is_plain_npy_file(file) {
        return Err(malformed(
            &dir.join(output::MANIFEST_FILE),
            format!("file `{file}` is not a plain .npy file name in the directory"),
        ));
    }
    let Some(len) = regular_file(&path, u64::MAX)? else { return Ok(()) };
    let found = npy_shape(&path, len)?;
    if found != shape {
        return Err(OutputError::Shape { what: file.to_string(), found, expected: shape.to_vec() });
    }
    Ok(())
}

/// The manifest ([`output::read_manifest_unguarded`]) with every name and file checked (see the module docs).
pub fn read_manifest(dir: &Path) -> Result<Manifest, OutputError> {
    let path = dir.join(output::MANIFEST_FILE);
    if regular_file(&path, MAX_JSON_BYTES)?.is_none() {
        return Err(OutputError::Read { path, source: std::io::Error::from(std::io::ErrorKind::NotFound) });
    }
    let m = output::read_manifest_unguarded(dir)?;
    let bad_name = |what: &str, name: &str| {
        malformed(&path, format!("{what} `{}` is not a plain identifier", name.escape_debug()))
    };
    for v in &m.vehicles {
        if !is_plain_name(v) {
            return Err(bad_name("vehicle", v));
        }
    }
    for t in &m.tubes {
        check_npy(dir, &t.file, &t.shape)?;
    }
    for r in &m.regions {
        if let Some(v) = &r.vehicle
            && !is_plain_name(v)
        {
            return Err(bad_name("vehicle", v));
        }
        check_npy(dir, &r.file, &r.shape)?;
    }
    Ok(m)
}

/// The report ([`output::read_report_unguarded`]) from a regular, bounded file, with plain vehicle names.
pub fn read_report(dir: &Path) -> Result<Report, OutputError> {
    let path = dir.join(output::REPORT_FILE);
    if regular_file(&path, MAX_JSON_BYTES)?.is_none() {
        return Err(OutputError::Read { path, source: std::io::Error::from(std::io::ErrorKind::NotFound) });
    }
    let r = output::read_report_unguarded(dir)?;
    if let Some(v) = r.vehicles.iter().find(|v| !is_plain_name(&v.name)) {
        return Err(malformed(
            &path,
            format!("vehicle `{}` is not a plain identifier", v.name.escape_debug()),
        ));
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_files_must_be_plain() {
        for ok in ["A", "V_2", "car-1"] {
            assert!(is_plain_name(ok), "{ok}");
        }
        for bad in ["", "../x", "a/b", "..", ".hidden", "a b", "x\\y", "-rf", "é"] {
            assert!(!is_plain_name(bad), "{bad}");
        }
        for ok in ["A.offline.npy", "road_xy.npy", "B-1.corridor.npy"] {
            assert!(is_plain_npy_file(ok), "{ok}");
        }
        for bad in
            ["../a.npy", "/etc/a.npy", "a/b.npy", ".npy", "..npy", "a..b.npy", ".a.npy", "a.png", "a.npy/"]
        {
            assert!(!is_plain_npy_file(bad), "{bad}");
        }
    }

    fn npy(shape: &str, data: usize) -> Vec<u8> {
        let mut h = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(' ');
        }
        h.push('\n');
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend((h.len() as u16).to_le_bytes());
        b.extend(h.as_bytes());
        b.extend(vec![0u8; data]);
        b
    }

    #[test]
    fn npy_headers_are_checked_against_the_file_length() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.npy");
        let check = |bytes: &[u8]| {
            std::fs::write(&p, bytes).unwrap();
            npy_shape(&p, bytes.len() as u64)
        };
        assert_eq!(check(&npy("(2, 3)", 24)).unwrap(), vec![2, 3]);
        assert_eq!(check(&npy("(5,)", 20)).unwrap(), vec![5]);
        // A header claiming 4 PB in a small file is refused without allocating.
        let e = check(&npy("(1000000, 1000000, 1000)", 24)).unwrap_err().to_string();
        assert!(e.contains("does not match"), "{e}");
        assert!(check(&npy("(18446744073709551615, 2)", 24)).is_err());
        assert!(check(b"\x93NUMPY\x01\x00\xff\xff").is_err());
        assert!(check(b"garbage").is_err());
        let mut f8 = npy("(2, 3)", 48);
        let at = f8.windows(3).position(|w| w == b"<f4").unwrap();
        f8[at + 2] = b'8';
        assert!(check(&f8).unwrap_err().to_string().contains("f32"));
    }

    #[cfg(unix)]
    #[test]
    fn links_and_fifos_are_not_read() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("a.npy");
        assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
        assert!(regular_file(&fifo, 10).is_err());
        let link = dir.path().join("b.npy");
        std::os::unix::fs::symlink("/etc/passwd", &link).unwrap();
        assert!(regular_file(&link, 1 << 20).is_err());
        assert_eq!(regular_file(&dir.path().join("none.npy"), 10).unwrap(), None);
    }
}
