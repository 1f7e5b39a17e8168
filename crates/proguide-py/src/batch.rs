//! Trajectories of many weight vectors at once (sampling, Python objectives).

/// The trajectories of `s` weight vectors (`samples` row-major `s x (dofs
/// n)`, DoF-major within a vector) into `planes`, of exactly `s x steps x
/// dofs` values, one plane per DoF: `planes[d s steps + i steps + t]` is
/// DoF `d` of trajectory `i` at step `t` (the layout `(dofs, s, steps)`, C
/// order). Each plane is one product `W_d Phi^T` (`W_d` the `s x n` block
/// of DoF `d`'s weights, `Phi` the row-major `steps x n` design) written
/// with unit strides; [`interleave`] turns the planes into trajectories.
pub(crate) fn planes(
    design: &[f64],
    steps: usize,
    n: usize,
    dofs: usize,
    samples: &[f64],
    s: usize,
    planes: &mut [f64],
) {
    let len = s * steps * dofs;
    assert!(
        design.len() == steps * n && samples.len() >= s * dofs * n && planes.len() == len,
        "batch::planes: sizes do not agree"
    );
    if len == 0 {
        return;
    }
    if s == 1 {
        // One trajectory: the product `Phi W` (`W` the `n x dofs` weights),
        // column-major `steps x dofs`, which is the planes' layout for one
        // row. (For one row faer picks another kernel for `W_d Phi^T` than
        // for `Phi W`, and the last bits would differ from the trajectories
        // this binding gave before; for two or more rows both give the same
        // numbers.)
        let phi = faer::MatRef::from_row_major_slice(design, steps, n);
        let w = faer::MatRef::from_column_major_slice(&samples[..dofs * n], n, dofs);
        let out = faer::MatMut::from_column_major_slice_mut(&mut planes[..len], steps, dofs);
        faer::linalg::matmul::matmul(out, faer::Accum::Replace, phi, w, 1.0, faer::Par::Seq);
        return;
    }
    // Phi^T, n x steps: entry (k, t) is design[t n + k].
    let phit = faer::MatRef::from_column_major_slice(design, n, steps);
    for (d, plane) in planes[..len].chunks_exact_mut(s * steps).enumerate() {
        // W_d, s x n: entry (i, k) is samples[i dofs n + d n + k].
        let w = faer::MatRef::from_row_major_slice_with_stride(
            &samples[d * n..s * dofs * n],
            s,
            n,
            dofs * n,
        );
        let out = faer::MatMut::from_row_major_slice_mut(plane, s, steps);
        faer::linalg::matmul::matmul(out, faer::Accum::Replace, w, phit, 1.0, faer::Par::Seq);
    }
}

/// The planes of [`planes`] as trajectories laid out `(s, steps, dofs)`
/// (each row-major `steps x dofs`, as NumPy gets them) into `dst`, whose
/// length says how many values count; every entry of `dst` is written.
pub(crate) fn interleave(planes: &[f64], dofs: usize, dst: &mut [f64]) {
    let m = dst.len() / dofs.max(1);
    match dofs {
        0 => {}
        1 => dst.copy_from_slice(&planes[..m]),
        2 => {
            let (a, b) = (&planes[..m], &planes[m..2 * m]);
            for (o, (x, y)) in dst.chunks_exact_mut(2).zip(a.iter().zip(b)) {
                o[0] = *x;
                o[1] = *y;
            }
        }
        _ => {
            for (j, o) in dst.chunks_exact_mut(dofs).enumerate() {
                for (d, v) in o.iter_mut().enumerate() {
                    *v = planes[d * m + j];
                }
            }
        }
    }
}

/// The trajectories `(s, steps, dofs)` of `s` weight vectors, computed in
/// chunks of samples ([`planes`] and [`interleave`] each).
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
    let mut work = Vec::new();
    for (i, chunk) in samples[..s * w].chunks(CHUNK * w).enumerate() {
        let k = chunk.len() / w;
        work.resize(k * block, 0.0);
        planes(design, steps, n, dofs, chunk, k, &mut work);
        interleave(
            &work,
            dofs,
            &mut out[i * CHUNK * block..(i * CHUNK + k) * block],
        );
    }
    out
}
