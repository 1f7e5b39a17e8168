//! Trajectories of many weight vectors at once (sampling, Python objectives).

/// The positions of `s` weight vectors (`samples` row-major `s x (dofs n)`,
/// DoF-major within a vector) into `cols`, laid out `(s, dofs, steps)`: the
/// samples are the `n x (s dofs)` column-major matrix whose column
/// `i * dofs + d` holds sample `i`'s weights of DoF `d`, so one product
/// `Phi W` (`design` is `steps x n`, row-major) gives them all.
pub(crate) fn positions(
    design: &[f64],
    steps: usize,
    n: usize,
    dofs: usize,
    samples: &[f64],
    s: usize,
    cols: &mut Vec<f64>,
) {
    // Only grow: the product overwrites every entry it uses.
    let len = steps * s * dofs;
    if cols.len() < len {
        cols.resize(len, 0.0);
    }
    let phi = faer::MatRef::from_row_major_slice(design, steps, n);
    let w = faer::MatRef::from_column_major_slice(&samples[..s * dofs * n], n, s * dofs);
    let dst = faer::MatMut::from_column_major_slice_mut(&mut cols[..len], steps, s * dofs);
    faer::linalg::matmul::matmul(dst, faer::Accum::Replace, phi, w, 1.0, faer::Par::Seq);
}

/// `cols` laid out `(s, dofs, steps)` into `dst` laid out `(s, steps, dofs)`
/// (the trajectories' row-major `steps x dofs` layout). `cols` may be
/// longer than `dst` (a reused buffer): only its first `dst.len()` count.
pub(crate) fn to_rows(cols: &[f64], steps: usize, dofs: usize, dst: &mut [f64]) {
    let block = steps * dofs;
    for (out, src) in dst.chunks_exact_mut(block).zip(cols.chunks_exact(block)) {
        if dofs == 1 {
            out.copy_from_slice(src);
            continue;
        }
        for (d, plane) in src.chunks_exact(steps).enumerate() {
            for (o, v) in out[d..].iter_mut().step_by(dofs).zip(plane) {
                *o = *v;
            }
        }
    }
}

/// [`to_rows`] into a new vector (filled once, never zeroed first: it is
/// handed to NumPy as it is), of the first `len` entries of `cols`.
pub(crate) fn rows_vec(cols: &[f64], len: usize, steps: usize, dofs: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(len);
    let block = steps * dofs;
    for src in cols[..len].chunks_exact(block) {
        if dofs == 1 {
            out.extend_from_slice(src);
            continue;
        }
        for t in 0..steps {
            out.extend((0..dofs).map(|d| src[d * steps + t]));
        }
    }
    out
}

/// The trajectories `(s, steps, dofs)` of `s` weight vectors, computed in
/// chunks of samples (one product each).
pub(crate) fn trajectories(
    design: &[f64],
    steps: usize,
    n: usize,
    dofs: usize,
    samples: &[f64],
    s: usize,
) -> Vec<f64> {
    const CHUNK: usize = 1024;
    let w = dofs * n;
    let block = steps * dofs;
    let mut out = vec![0.0; s * block];
    let mut cols = Vec::new();
    for (i, chunk) in samples[..s * w].chunks(CHUNK * w).enumerate() {
        let k = chunk.len() / w;
        positions(design, steps, n, dofs, chunk, k, &mut cols);
        to_rows(
            &cols,
            steps,
            dofs,
            &mut out[i * CHUNK * block..(i * CHUNK + k) * block],
        );
    }
    out
}
