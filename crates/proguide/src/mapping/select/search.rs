//! The search over `alpha`: a logarithmic lattice bounded by the spread of
//! the environments, hill climbing on it and refinement around the best
//! point; [`fit_modal`] fits one GP per mode with it.

use super::*;

/// `10^(k / LATTICE)`.
pub(super) fn lattice_alpha(k: i64) -> f64 {
    10f64.powf(k as f64 / LATTICE as f64)
}

/// The nearest lattice index of `alpha`.
pub(super) fn lattice_index(alpha: f64) -> i64 {
    (alpha.log10() * LATTICE as f64).round() as i64
}

/// The coarse decades from the environments' spread (module docs).
pub(super) fn spread_decades(data: &Data) -> [i64; 2] {
    let idx = spread_indices(data.m, SPREAD_MAX_ENTRIES);
    let n = idx.len();
    let mut d2_max = 0.0f64;
    let mut nn = vec![f64::INFINITY; n];
    for a in 0..n {
        for b in a + 1..n {
            let d2: f64 = data
                .env(idx[a])
                .iter()
                .zip(data.env(idx[b]))
                .map(|(x, y)| (x - y) * (x - y))
                .sum();
            d2_max = d2_max.max(d2);
            if d2 > 0.0 {
                nn[a] = nn[a].min(d2);
                nn[b] = nn[b].min(d2);
            }
        }
    }
    if !(d2_max > 0.0 && d2_max.is_finite()) {
        return [-2, 2];
    }
    let mut finite: Vec<f64> = nn.into_iter().filter(|v| v.is_finite()).collect();
    finite.sort_by(f64::total_cmp);
    let d2_nn = finite[finite.len() / 2];
    let lo = (0.01 / d2_max).log10().floor() as i64;
    let hi = (10.0 / d2_nn).log10().ceil() as i64;
    let clamp = |v: i64| v.clamp(-MAX_DECADE, MAX_DECADE);
    [clamp(lo), clamp(hi.max(lo))]
}

/// Scores by lattice index, evaluated on demand (all on one dataset).
pub(super) struct Scores<'a> {
    data: &'a Data,
    /// Per lattice index: the score and its standard error.
    cache: BTreeMap<i64, (f64, f64)>,
    tried: Vec<(f64, f64)>,
    bounds: [i64; 2],
}

impl<'a> Scores<'a> {
    pub(super) fn new(data: &'a Data, bounds: [i64; 2]) -> Self {
        Scores {
            data,
            cache: BTreeMap::new(),
            tried: Vec::new(),
            bounds,
        }
    }

    pub(super) fn get(&mut self, k: i64) -> f64 {
        self.get_with_error(k).0
    }

    /// The score of `k` and its standard error over the entries.
    pub(super) fn get_with_error(&mut self, k: i64) -> (f64, f64) {
        if let Some(v) = self.cache.get(&k) {
            return *v;
        }
        let a = lattice_alpha(k);
        let v =
            score(self.data, a, false).map_or((f64::NEG_INFINITY, 0.0), |s| (s.total, s.std_error));
        self.cache.insert(k, v);
        self.tried.push((a, v.0));
        v
    }

    /// The one-standard-error rule from the best point `k` (module docs):
    /// the smallest `alpha` (the smoothest mapping) whose score is within
    /// one standard error of `k`'s, found by walking down from `k` in
    /// quarter decades while the score stays within it, then in sixteenths
    /// between the last point within and the first one outside.
    pub(super) fn smoothest_within_one_error(&mut self, k: i64) -> i64 {
        let (best, se) = self.get_with_error(k);
        if best == f64::NEG_INFINITY {
            return k;
        }
        let floor = best - se;
        let within = |s: &mut Self, j: i64| j >= s.bounds[0] && s.get(j) >= floor;
        let quarter = LATTICE / 4;
        let mut last = k;
        while within(self, last - quarter) {
            last -= quarter;
        }
        // The first quarter step below `last` is outside; try the
        // sixteenths between them, from the nearest.
        let top = last;
        for j in (1..quarter).map(|d| top - d) {
            if within(self, j) {
                last = j;
            } else {
                break;
            }
        }
        last
    }

    /// Hill climb in steps of `step` lattice units from `k`: score both
    /// neighbours, move to the better one if it beats `k`, then keep moving
    /// that way while the score improves. Returns the last point.
    pub(super) fn climb(&mut self, mut k: i64, step: i64) -> i64 {
        let mut best = self.get(k);
        let inside = |j: i64, b: [i64; 2]| j >= b[0] && j <= b[1];
        let mut dir = 0i64;
        let mut top = best;
        for d in [1i64, -1] {
            let j = k + d * step;
            if inside(j, self.bounds) {
                let v = self.get(j);
                if v > top {
                    top = v;
                    dir = d;
                }
            }
        }
        if dir == 0 {
            return k;
        }
        k += dir * step;
        best = top;
        loop {
            let j = k + dir * step;
            if !inside(j, self.bounds) {
                return k;
            }
            let v = self.get(j);
            if v > best {
                best = v;
                k = j;
            } else {
                return k;
            }
        }
    }
}

/// Steps (lattice units) of the refinement levels.
pub(super) fn refine_steps(levels: u32) -> Vec<i64> {
    [LATTICE / 4, 1].into_iter().take(levels as usize).collect()
}

/// Choose `alpha` for the GPs of `envs` (`M x E`), `means` and `vars`
/// (`M x W`; variances floored at `var_floor`) by the LOO log-likelihood of
/// the stored means over the grid `grid` (see the [module docs](crate::mapping::select)).
/// Validation as [`crate::mapping::Mapping::fit`], plus `M >= 2`; errors with
/// [`Error::Numerical`] if every candidate is rejected.
pub fn select_alpha(
    envs: &[Vec<f64>],
    means: &[Vec<f64>],
    vars: &[Vec<f64>],
    var_floor: f64,
    grid: &AlphaGrid,
) -> Result<Selection> {
    grid.validate()?;
    let data = Data::new(envs, means, vars, var_floor)?;
    let [lo, hi] = match grid.decades {
        Some([lo, hi]) => [lo as i64, hi as i64],
        None => spread_decades(&data),
    };
    let bounds = [
        ((lo - MAX_EXTEND).max(-MAX_DECADE)) * LATTICE,
        ((hi + MAX_EXTEND).min(MAX_DECADE)) * LATTICE,
    ];
    // The coarse scan, on a subsample above coarse_max_entries.
    let sub = (data.m > grid.coarse_max_entries)
        .then(|| data.subset(&spread_indices(data.m, grid.coarse_max_entries)));
    let coarse_data = sub.as_ref().unwrap_or(&data);
    let mut coarse = Scores::new(coarse_data, bounds);
    let (mut a, mut b) = (lo, hi);
    for dec in a..=b {
        coarse.get(dec * LATTICE);
    }
    let best_of =
        |s: &Scores<'_>, a: i64, b: i64| -> (i64, f64) {
            (a..=b).map(|d| (d, s.cache[&(d * LATTICE)].0)).fold(
                (a, f64::NEG_INFINITY),
                |acc, x| if x.1 > acc.1 { x } else { acc },
            )
        };
    let mut ext = 0;
    loop {
        let (d, v) = best_of(&coarse, a, b);
        if v == f64::NEG_INFINITY || ext >= MAX_EXTEND {
            break;
        }
        if d == a && a > -MAX_DECADE {
            a -= 1;
            coarse.get(a * LATTICE);
        } else if d == b && b < MAX_DECADE {
            b += 1;
            coarse.get(b * LATTICE);
        } else {
            break;
        }
        ext += 1;
    }
    let (d0, v0) = best_of(&coarse, a, b);
    if v0 == f64::NEG_INFINITY && sub.is_none() {
        return Err(no_candidate(&coarse.tried));
    }
    let coarse_entries = coarse_data.m;
    let (coarse_tried, coarse_cache) = (coarse.tried, coarse.cache);
    let mut full = Scores::new(&data, bounds);
    if sub.is_none() {
        full.cache = coarse_cache;
        full.tried = coarse_tried.clone();
    }
    let mut k = d0 * LATTICE;
    for step in refine_steps(grid.refine_levels) {
        k = full.climb(k, step);
    }
    finish(
        full,
        k,
        grid.rule,
        if sub.is_some() {
            coarse_tried
        } else {
            Vec::new()
        },
        coarse_entries,
    )
}

/// Re-choose `alpha` near `from` (the loop's re-choice): the refinement
/// climbs of [`select_alpha`] on all entries, starting at the lattice point
/// nearest `from`, within the decades of the environments' spread extended
/// by 3 (or `grid.decades`, extended likewise, and always including `from`).
pub fn refine_alpha(
    envs: &[Vec<f64>],
    means: &[Vec<f64>],
    vars: &[Vec<f64>],
    var_floor: f64,
    grid: &AlphaGrid,
    from: f64,
) -> Result<Selection> {
    grid.validate()?;
    GpConfig {
        alpha: from,
        var_floor,
    }
    .validate()?;
    let data = Data::new(envs, means, vars, var_floor)?;
    let [lo, hi] = match grid.decades {
        Some([lo, hi]) => [lo as i64, hi as i64],
        None => spread_decades(&data),
    };
    let start = lattice_index(from).clamp(-MAX_DECADE * LATTICE, MAX_DECADE * LATTICE);
    let bounds = [
        ((lo - MAX_EXTEND).max(-MAX_DECADE) * LATTICE).min(start),
        ((hi + MAX_EXTEND).min(MAX_DECADE) * LATTICE).max(start),
    ];
    let mut full = Scores::new(&data, bounds);
    let mut k = start;
    let steps = match grid.refine_levels {
        0 => vec![LATTICE],
        l => refine_steps(l),
    };
    for step in steps {
        k = full.climb(k, step);
    }
    finish(full, k, grid.rule, Vec::new(), 0)
}

pub(super) fn no_candidate(tried: &[(f64, f64)]) -> Error {
    Error::Numerical(format!(
        "kernel selection: every candidate alpha ({}) was rejected: K + Sigma is not positive \
         definite with any jitter or too ill-conditioned for leave-one-out; raise var_floor",
        tried
            .iter()
            .map(|(a, _)| format!("{a:.3e}"))
            .collect::<Vec<_>>()
            .join(", ")
    ))
}

pub(super) fn finish(
    mut s: Scores<'_>,
    k: i64,
    rule: AlphaRule,
    coarse: Vec<(f64, f64)>,
    coarse_entries: usize,
) -> Result<Selection> {
    let (peak, std_error) = s.get_with_error(k);
    if peak == f64::NEG_INFINITY {
        return Err(no_candidate(&s.tried));
    }
    let chosen = match rule {
        AlphaRule::Best => k,
        AlphaRule::OneStandardError => s.smoothest_within_one_error(k),
    };
    Ok(Selection {
        alpha: lattice_alpha(chosen),
        loo_log_likelihood: s.get(chosen),
        peak_alpha: lattice_alpha(k),
        peak_log_likelihood: peak,
        std_error,
        tried: s.tried,
        coarse,
        coarse_entries,
    })
}

/// The self-improvement loop's initial mapping: [`ModalMapping::fit`] with
/// `config` when `auto` is `None`, else [`KernelTracker::fit`] (each mode's
/// `alpha` chosen from its entries) and the tracker for the loop's re-choices.
pub fn fit_modal(
    auto: Option<&KernelSelection>,
    config: GpConfig,
    obstacles: Vec<String>,
    envs: Vec<Vec<f64>>,
    means: Vec<Vec<f64>>,
    vars: Vec<Vec<f64>>,
    modes: Vec<Mode>,
) -> Result<(ModalMapping, Option<KernelTracker>)> {
    match auto {
        None => Ok((
            ModalMapping::fit(config, obstacles, envs, means, vars, modes)?,
            None,
        )),
        Some(s) => {
            let (m, t) = KernelTracker::fit(s, config, obstacles, envs, means, vars, modes)?;
            Ok((m, Some(t)))
        }
    }
}
