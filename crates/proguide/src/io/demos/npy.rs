//! NPY arrays of shape `(n_demos, n_steps, n_dofs)`, float64, read and
//! written with `npyz`.

use super::DemoSet;
use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::io::text::{read_bytes, sniff};
use crate::limits::{self, check_value, MAX_DOFS};
use crate::promp::{default_dof_names, Demo};
use std::path::Path;

/// Read an NPY float64 array of shape `(n_demos, n_steps, n_dofs)`; DoF names
/// are `x0, x1, ...`.
pub fn read_demos_npy(path: &Path) -> Result<DemoSet> {
    parse_demos_npy(&read_bytes(path)?, path)
}

/// Parse NPY bytes: `(n_demos, n_steps, n_dofs)` float64, read with `npyz`.
///
/// Before `npyz` sees the header, its length is checked against
/// [`MAX_NPY_HEADER_BYTES`](crate::limits::MAX_NPY_HEADER_BYTES) and one
/// lexical pass (`scan_header`) bounds its nesting, rejects duplicate and
/// unknown keys and reads the shape, so that the declared sizes are checked
/// (with checked arithmetic, against the data actually present) before
/// anything of those sizes is allocated or multiplied.
pub fn parse_demos_npy(bytes: &[u8], path: &Path) -> Result<DemoSet> {
    let hdr = |m: String| Error::parse(path, "NPY header", m);
    if !bytes.starts_with(b"\x93NUMPY") {
        return Err(hdr(format!(
            "not a valid NPY file: it does not start with the NPY magic string \\x93NUMPY{}",
            match sniff(bytes) {
                Some(k) => format!(" (this is {k})"),
                None => String::new(),
            }
        )));
    }
    if bytes.len() < 10 {
        return Err(hdr(
            "not a valid NPY file: truncated before the header length".into(),
        ));
    }
    let major = bytes[6];
    let (hlen, start) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10usize),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(hdr(
                    "not a valid NPY file: truncated before the header length".into(),
                ));
            }
            let l = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
            (usize::try_from(l).unwrap_or(usize::MAX), 12usize)
        }
        v => {
            return Err(hdr(format!(
                "unsupported NPY format version {v}.{} (versions 1, 2 and 3 are read)",
                bytes[7]
            )))
        }
    };
    if hlen > limits::MAX_NPY_HEADER_BYTES {
        return Err(hdr(format!(
            "the header declares {hlen} bytes, above the limit of {} (proguide::limits::MAX_NPY_HEADER_BYTES)",
            limits::MAX_NPY_HEADER_BYTES
        )));
    }
    let data_start = start + hlen;
    if data_start > bytes.len() {
        return Err(hdr(format!(
            "the header declares {hlen} bytes, but the file has only {} after the header length",
            bytes.len() - start
        )));
    }
    let shape = scan_header(&bytes[start..data_start]).map_err(hdr)?;
    let data_len = (bytes.len() - data_start) as u64;
    let needed = shape
        .iter()
        .try_fold(1u64, |a, &s| a.checked_mul(s))
        .and_then(|c| c.checked_mul(8));
    let data_err = |needed: Option<u64>| {
        Error::parse(
            path,
            "NPY data",
            format!(
                "shape {shape:?} needs {} bytes of float64 data, but the file has {data_len} after the header",
                needed
                    .map(|b| b.to_string())
                    .unwrap_or_else(|| "more than 2^64".into()),
            ),
        )
    };
    if needed.is_none() {
        // npyz multiplies the shape out: refuse an overflowing one first.
        return Err(data_err(needed));
    }
    // npyz parses the header (Python literal, dtype, order). Its messages may
    // span lines (the literal parser draws the position): keep one line.
    // npyz knows only explicit byte orders: a native ('=f8') or unmarked
    // ('f8') float64 descriptor, which NumPy reads as this machine's order,
    // is handed to it spelled out, in a version-2 header (whose 4-byte
    // length takes the changed header).
    let explicit = explicit_order(&bytes[start..data_start]).map(|header| {
        let mut b = b"\x93NUMPY\x02\x00".to_vec();
        b.extend((header.len() as u32).to_le_bytes());
        b.extend(header.as_bytes());
        b.extend(&bytes[data_start..]);
        b
    });
    let bytes = explicit.as_deref().unwrap_or(bytes);
    let npy = npyz::NpyFile::new(bytes).map_err(|e| {
        let m = e.to_string();
        hdr(format!(
            "malformed header: {}",
            m.split_whitespace().collect::<Vec<_>>().join(" ")
        ))
    })?;
    let dtype = npy.dtype();
    let is_f64 = matches!(&dtype, npyz::DType::Plain(t)
        if t.type_char() == npyz::TypeChar::Float && t.size_field() == 8);
    if !is_f64 {
        return Err(hdr(format!(
            "dtype is {:?}, expected float64 ('<f8'); convert with arr.astype(np.float64)",
            dtype.descr()
        )));
    }
    let fortran = npy.order() == npyz::Order::Fortran;
    if shape.len() != 3 {
        return Err(hdr(format!(
            "array has {} dimensions (shape {shape:?}), expected 3: (n_demos, n_steps, n_dofs)",
            shape.len()
        )));
    }
    let names = ["n_demos", "n_steps", "n_dofs"];
    for (k, &s) in shape.iter().enumerate() {
        if s == 0 {
            return Err(hdr(format!(
                "shape {shape:?} has a zero-sized dimension ({} = 0)",
                names[k]
            )));
        }
    }
    if shape[1] < 2 {
        return Err(hdr(format!(
            "shape {shape:?}: n_steps = {}, a demonstration needs at least 2 samples",
            shape[1]
        )));
    }
    if shape[2] > MAX_DOFS as u64 {
        return Err(hdr(format!(
            "shape {shape:?}: n_dofs = {} is above the limit of {MAX_DOFS} (proguide::limits::MAX_DOFS)",
            shape[2]
        )));
    }
    if needed != Some(data_len) {
        return Err(data_err(needed));
    }
    let (m, n, d) = (shape[0] as usize, shape[1] as usize, shape[2] as usize);
    let data: Vec<f64> = npy
        .into_vec()
        .map_err(|e| Error::parse(path, "NPY data", e.to_string()))?;
    debug_assert_eq!(m * n * d, data.len());
    let mut demos = Vec::with_capacity(m);
    for i in 0..m {
        let mut points = Vec::with_capacity(n * d);
        for t in 0..n {
            for k in 0..d {
                let idx = if fortran {
                    i + m * (t + n * k)
                } else {
                    (i * n + t) * d + k
                };
                let v = data[idx];
                check_value(v)
                    .map_err(|msg| Error::parse(path, format!("element [{i}, {t}, {k}]"), msg))?;
                points.push(v);
            }
        }
        demos.push(Demo {
            dofs: d,
            points,
            times: None,
        });
    }
    Ok(DemoSet {
        dof_names: default_dof_names(d),
        demos,
    })
}

/// One lexical pass over the NPY header text, before `npyz` parses it:
/// brackets nest at most 8 deep, strings have no escapes, the keys of the
/// top-level dict (the quoted strings followed by `:` at depth 1) are
/// `descr`, `fortran_order` and `shape`, each exactly once, and the value
/// of `shape` is a tuple of plain decimal integers (each at most
/// `u64::MAX`), which is returned. Errors name the header byte.
fn scan_header(h: &[u8]) -> std::result::Result<Vec<u64>, String> {
    let at = |i: usize, m: &str| format!("malformed header: {m} at header byte {i}");
    let skip_ws = |mut j: usize| {
        while j < h.len() && h[j].is_ascii_whitespace() {
            j += 1;
        }
        j
    };
    let (mut i, mut depth) = (0usize, 0usize);
    let mut keys: Vec<String> = Vec::new();
    let mut shape = None;
    while i < h.len() {
        let c = h[i];
        match c {
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > 8 {
                    return Err(at(i, "nested too deeply"));
                }
                i += 1;
            }
            b')' | b']' | b'}' => {
                depth = depth.saturating_sub(1);
                i += 1;
            }
            b'\'' | b'"' => {
                let s = i + 1;
                let mut e = s;
                while e < h.len() && h[e] != c {
                    if h[e] == b'\\' {
                        return Err(at(e, "escapes are not supported in strings"));
                    }
                    e += 1;
                }
                if e >= h.len() {
                    return Err(at(i, "unterminated string"));
                }
                i = skip_ws(e + 1);
                if depth != 1 || h.get(i) != Some(&b':') {
                    continue;
                }
                let k = String::from_utf8_lossy(&h[s..e]).into_owned();
                if !["descr", "fortran_order", "shape"].contains(&k.as_str()) {
                    return Err(format!(
                        "unknown header key {k:?} (expected descr, fortran_order, shape)"
                    ));
                }
                if keys.contains(&k) {
                    return Err(format!("duplicate header key {k:?}"));
                }
                if k == "shape" {
                    let (dims, end) = scan_shape(h, skip_ws(i + 1))?;
                    shape = Some(dims);
                    i = end;
                }
                keys.push(k);
            }
            _ => i += 1,
        }
    }
    for k in ["descr", "fortran_order", "shape"] {
        if !keys.iter().any(|x| x == k) {
            return Err(format!("missing header key '{k}'"));
        }
    }
    Ok(shape.unwrap_or_default())
}

/// The tuple of decimal integers starting at `h[i]` (`(`) and the index
/// after its `)`.
fn scan_shape(h: &[u8], mut i: usize) -> std::result::Result<(Vec<u64>, usize), String> {
    let bad = |i: usize| {
        format!("shape is not a tuple of non-negative decimal integers (at header byte {i})")
    };
    if h.get(i) != Some(&b'(') {
        return Err(bad(i));
    }
    i += 1;
    let mut dims = Vec::new();
    loop {
        while i < h.len() && h[i].is_ascii_whitespace() {
            i += 1;
        }
        match h.get(i) {
            Some(b')') => return Ok((dims, i + 1)),
            Some(c) if c.is_ascii_digit() => {
                let s = i;
                while i < h.len() && h[i].is_ascii_digit() {
                    i += 1;
                }
                let digits = std::str::from_utf8(&h[s..i]).unwrap_or("");
                let n = digits.parse::<u64>().map_err(|_| {
                    format!("shape entry {digits} is too large (at header byte {s})")
                })?;
                dims.push(n);
                while i < h.len() && h[i].is_ascii_whitespace() {
                    i += 1;
                }
                match h.get(i) {
                    Some(b',') => i += 1,
                    Some(b')') => {}
                    _ => return Err(bad(i)),
                }
            }
            _ => return Err(bad(i)),
        }
    }
}

/// Write demonstrations as an NPY float64 array `(n_demos, n_steps, n_dofs)`
/// (atomically). All demonstrations must have the same number of samples and
/// DoFs; otherwise use the CSV format.
pub fn write_demos_npy(path: &Path, demos: &[Demo]) -> Result<()> {
    use npyz::WriterBuilder;
    let first = demos
        .first()
        .ok_or_else(|| Error::invalid("demos", "no demonstrations to write").in_file(path))?;
    let (n, d) = (first.len(), first.dofs);
    if d == 0 || n == 0 {
        return Err(Error::invalid("demos[0]", "is empty (no samples or no DoFs)").in_file(path));
    }
    for (i, demo) in demos.iter().enumerate() {
        if demo.dofs != d || demo.len() != n || demo.points.len() != n * d {
            return Err(Error::invalid(
                format!("demos[{i}]"),
                format!(
                    "has {} samples of {} DoFs, demos[0] has {n} of {d}: an NPY array needs equal lengths (write CSV instead)",
                    demo.len(),
                    demo.dofs
                ),
            )
            .in_file(path));
        }
        crate::error::check_finite(&format!("demos[{i}]"), &demo.points)
            .map_err(|e| e.in_file(path))?;
    }
    let mut buf: Vec<u8> = Vec::new();
    let io_err = |e: std::io::Error| Error::io(path, e);
    {
        let mut w = npyz::WriteOptions::<f64>::new()
            .default_dtype()
            .shape(&[demos.len() as u64, n as u64, d as u64])
            .writer(&mut buf)
            .begin_nd()
            .map_err(io_err)?;
        for demo in demos {
            w.extend(demo.points.iter().copied()).map_err(io_err)?;
        }
        w.finish().map_err(io_err)?;
    }
    write_atomic(path, &buf)
}

/// The header with a native (`'=f8'`) or unmarked (`'f8'`) float64
/// descriptor written with this machine's byte order (`'<f8'` or `'>f8'`);
/// `None` when the descriptor is anything else (left to npyz).
fn explicit_order(header: &[u8]) -> Option<String> {
    let h = std::str::from_utf8(header).ok()?;
    let order = if cfg!(target_endian = "little") {
        '<'
    } else {
        '>'
    };
    ["'=f8'", "'f8'", "\"=f8\"", "\"f8\""].iter().find_map(|d| {
        let at = h.find(d)?;
        let q = &d[..1];
        // Only the value of `descr`: its key, a colon, then the descriptor.
        let before = h[..at].trim_end().strip_suffix(':')?.trim_end();
        (before.ends_with("'descr'") || before.ends_with("\"descr\"")).then_some(())?;
        Some(format!("{}{q}{order}f8{q}{}", &h[..at], &h[at + d.len()..]))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn npy(header: &str, data: &[f64]) -> Vec<u8> {
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend((header.len() as u16).to_le_bytes());
        b.extend(header.as_bytes());
        b.extend(data.iter().flat_map(|v| v.to_le_bytes()));
        b
    }

    fn err(header: &str, data: &[f64]) -> String {
        let e = parse_demos_npy(&npy(header, data), Path::new("t.npy")).unwrap_err();
        let m = e.to_string();
        assert!(m.contains("t.npy") && !m.contains('\n'), "{m}");
        m
    }

    #[test]
    fn the_scan_reads_the_shape_and_bounds_the_header() {
        let h = "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3, 1), }";
        assert_eq!(scan_header(h.as_bytes()), Ok(vec![2, 3, 1]));
        let h = "{'shape': ( 4 ,5,), 'descr': '>f8', 'fortran_order': True}";
        assert_eq!(scan_header(h.as_bytes()), Ok(vec![4, 5]));
        let deep = format!("{{'descr': {}'<f8'{}}}", "[".repeat(9), "]".repeat(9));
        assert!(err(&deep, &[]).contains("nested too deeply"));
        let h = "{'descr': '<f8', 'fortran_order': False, 'shape': (0x10, 2, 1), }";
        assert!(err(h, &[]).contains("shape is not a tuple"));
        let h = "{'descr': '<f8', 'fortran_order': False, 'shape': (1, 2, 1), 'x': 1}";
        assert!(err(h, &[1.0, 2.0]).contains("unknown header key \"x\""));
        let h = "{'descr': '<f8', 'shape': (1, 2, 1), }";
        assert!(err(h, &[1.0, 2.0]).contains("missing header key 'fortran_order'"));
    }

    #[test]
    fn native_and_unmarked_float64_descriptors_read_as_this_machines_order() {
        // NumPy reads '=f8' and 'f8' in the reader's byte order; so do we.
        let data = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        for d in ["'=f8'", "'f8'", "\"=f8\""] {
            let h = format!("{{'descr': {d}, 'fortran_order': False, 'shape': (1, 3, 2), }}");
            let set = parse_demos_npy(&npy(&h, &data), Path::new("t.npy")).unwrap();
            assert_eq!(set.demos[0].points, data.to_vec(), "{d}");
        }
        // Another native type is still refused, in one line naming the file.
        let h = "{'descr': '=f4', 'fortran_order': False, 'shape': (1, 3, 2), }";
        assert!(err(h, &data).contains("invalid type string"));
        // The key must be descr: a value elsewhere is not rewritten.
        assert_eq!(explicit_order(b"{'descr': '<f8', 'x': 'f8'}"), None);
    }

    #[test]
    fn npyz_errors_become_one_line_and_values_read_in_order() {
        // A literal npyz's parser refuses (its message spans several lines).
        let h = "{'descr': '<f8', 'fortran_order': Flase, 'shape': (1, 2, 1), }";
        assert!(err(h, &[1.0, 2.0]).contains("malformed header"));
        let h = "{'descr': '<f8', 'fortran_order': False, 'shape': (1, 3, 2), }";
        let set =
            parse_demos_npy(&npy(h, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]), Path::new("t.npy")).unwrap();
        assert_eq!(set.demos[0].points, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        // Fortran order: element [0, t, k] is at t + 3 k.
        let h = "{'descr': '<f8', 'fortran_order': True, 'shape': (1, 3, 2), }";
        let set =
            parse_demos_npy(&npy(h, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]), Path::new("t.npy")).unwrap();
        assert_eq!(set.demos[0].points, vec![1.0, 4.0, 2.0, 5.0, 3.0, 6.0]);
    }
}
