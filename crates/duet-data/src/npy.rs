//! A minimal reader for NumPy `.npy` files: format versions 1.0 and 2.0, little-endian `<f4`, C
//! order, any number of dimensions. That is what InterHuman's processed motions are; anything
//! else is refused with a message rather than guessed at.
//!
//! Layout (numpy's `format.py`): the magic `\x93NUMPY`, a major and minor version byte, the
//! header length (u16 LE in 1.0, u32 LE in 2.0), an ASCII Python dict literal such as
//! `{'descr': '<f4', 'fortran_order': False, 'shape': (120, 492), }`, then the raw values.

use std::path::{Path, PathBuf};

const MAGIC: &[u8] = b"\x93NUMPY";

/// A C-order f32 array.
#[derive(Clone, Debug, PartialEq)]
pub struct NpyArray {
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

#[derive(Debug, thiserror::Error)]
#[error("{path}: {reason}")]
pub struct NpyError {
    pub path: PathBuf,
    pub reason: String,
}

/// Reads an `.npy` file from disk.
pub fn read_file(path: &Path) -> Result<NpyArray, NpyError> {
    let bytes = duet_motion::budget::read_file(path, duet_motion::budget::MAX_BINARY_BYTES)
        .map_err(|e| NpyError {
            path: path.to_owned(),
            reason: format!("cannot read: {}", e.into_io()),
        })?;
    parse(&bytes).map_err(|reason| NpyError {
        path: path.to_owned(),
        reason,
    })
}

/// Parses the bytes of an `.npy` file; the error says what is wrong with them.
pub fn parse(bytes: &[u8]) -> Result<NpyArray, String> {
    let rest = bytes
        .strip_prefix(MAGIC)
        .ok_or("not a .npy file (missing the \\x93NUMPY magic)")?;
    let (major, minor) = match rest {
        [major, minor, ..] => (*major, *minor),
        _ => return Err("truncated before the version".into()),
    };
    let rest = &rest[2..];
    let (header_len, rest) = match major {
        1 => {
            let len = rest.get(..2).ok_or("truncated header length")?;
            (u16::from_le_bytes([len[0], len[1]]) as usize, &rest[2..])
        }
        2 => {
            let len = rest.get(..4).ok_or("truncated header length")?;
            let len = u32::from_le_bytes([len[0], len[1], len[2], len[3]]) as usize;
            (len, &rest[4..])
        }
        _ => {
            return Err(format!(
                "format version {major}.{minor} is not supported (1.0, 2.0)"
            ));
        }
    };
    let header = rest
        .get(..header_len)
        .ok_or_else(|| format!("header of {header_len} bytes runs past the end of the file"))?;
    let header = std::str::from_utf8(header).map_err(|_| "header is not ASCII text")?;
    let header = Header::parse(header)?;
    if header.descr != "<f4" {
        return Err(format!(
            "dtype '{}' is not supported (only little-endian float32, '<f4')",
            header.descr
        ));
    }
    if header.fortran_order {
        return Err("Fortran-order arrays are not supported (only C order)".into());
    }
    let count = header
        .shape
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or("shape overflows")?;
    let body = &rest[header_len..];
    let expected = count.checked_mul(4).ok_or("shape overflows")?;
    if body.len() != expected {
        return Err(format!(
            "shape {:?} needs {expected} bytes of data, the file holds {}",
            header.shape,
            body.len()
        ));
    }
    let data = body
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Ok(NpyArray {
        shape: header.shape,
        data,
    })
}

/// The three keys of the header dict.
struct Header {
    descr: String,
    fortran_order: bool,
    shape: Vec<usize>,
}

impl Header {
    /// Parses the dict literal numpy writes. Only the forms numpy itself produces are accepted:
    /// quoted keys, a quoted `descr`, `True`/`False`, and a tuple of integers.
    fn parse(text: &str) -> Result<Self, String> {
        let inner = text
            .trim()
            .strip_prefix('{')
            .and_then(|t| t.strip_suffix('}'))
            .ok_or("header is not a dict literal")?;
        let value_of = |key: &str| -> Result<&str, String> {
            let quoted = [format!("'{key}'"), format!("\"{key}\"")];
            let at = quoted
                .iter()
                .find_map(|q| inner.find(q.as_str()).map(|i| i + q.len()))
                .ok_or_else(|| format!("header has no '{key}'"))?;
            inner[at..]
                .trim_start()
                .strip_prefix(':')
                .map(str::trim_start)
                .ok_or_else(|| format!("header key '{key}' has no value"))
        };
        let descr = value_of("descr")?;
        let quote = descr.chars().next().filter(|c| *c == '\'' || *c == '"');
        let descr = quote
            .and_then(|q| descr[1..].split(q).next())
            .ok_or("header 'descr' is not a string")?
            .to_owned();
        let fortran = value_of("fortran_order")?;
        let fortran_order = if fortran.starts_with("True") {
            true
        } else if fortran.starts_with("False") {
            false
        } else {
            return Err("header 'fortran_order' is neither True nor False".into());
        };
        let shape = value_of("shape")?;
        let tuple = shape
            .strip_prefix('(')
            .and_then(|s| s.split(')').next())
            .ok_or("header 'shape' is not a tuple")?;
        let shape = tuple
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| {
                s.trim_end_matches('L')
                    .parse::<usize>()
                    .map_err(|_| format!("header 'shape' entry '{s}' is not a size"))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            descr,
            fortran_order,
            shape,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(version: u8, header: &str, values: &[f32]) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        out.extend([version, 0]);
        if version == 1 {
            out.extend((header.len() as u16).to_le_bytes());
        } else {
            out.extend((header.len() as u32).to_le_bytes());
        }
        out.extend(header.as_bytes());
        for v in values {
            out.extend(v.to_le_bytes());
        }
        out
    }

    const H23: &str = "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }\n";

    #[test]
    fn reads_versions_1_and_2() {
        let values = [1.0, 2.0, 3.0, 4.0, 5.0, -6.5];
        for version in [1, 2] {
            let a = parse(&file(version, H23, &values)).unwrap();
            assert_eq!(a.shape, vec![2, 3]);
            assert_eq!(a.data, values);
        }
        let one = "{'descr': '<f4', 'fortran_order': False, 'shape': (4,), }";
        assert_eq!(parse(&file(1, one, &[0.0; 4])).unwrap().shape, vec![4]);
    }

    #[test]
    fn refuses_what_it_cannot_read() {
        let cases = [
            (file(1, H23, &[0.0; 5]), "needs 24 bytes"),
            (file(3, H23, &[0.0; 6]), "version 3"),
            (
                file(1, &H23.replace("<f4", "<f8"), &[0.0; 12]),
                "dtype '<f8'",
            ),
            (file(1, &H23.replace("<f4", ">f4"), &[0.0; 6]), "'>f4'"),
            (file(1, &H23.replace("False", "True"), &[0.0; 6]), "Fortran"),
            (file(1, &H23.replace("(2, 3)", "(2, x)"), &[0.0; 6]), "'x'"),
            (b"\x93NUMPY\x01".to_vec(), "truncated"),
            (b"PK\x03\x04 a zip".to_vec(), "magic"),
            (file(1, "{'descr': '<f4'}", &[]), "fortran_order"),
        ];
        for (bytes, needle) in cases {
            let err = parse(&bytes).unwrap_err();
            assert!(err.contains(needle), "{err} should mention {needle}");
        }
        // A header longer than the file.
        let mut short = file(1, H23, &[]);
        short.truncate(20);
        assert!(parse(&short).unwrap_err().contains("past the end"));
    }
}
