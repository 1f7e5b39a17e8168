#!/usr/bin/env python3
"""Independent single-threaded, vectorized NumPy baseline of the proguide
particle self-improvement experiment (SPEC §5, §8.3).

Timing baseline only: nothing in the product depends on this file, and it is
not bit-compatible with the Rust implementation (own demonstrator, own RNG).

Pieces (SPEC section in brackets):
  * ProMP basis and ridge fit [§1]: N = 10 normalized Gaussian RBFs per DoF,
    width 0.7/(N-1), T = 200, ridge 1e-6; demos resampled to T by linear
    interpolation over the normalized sample index.
  * Synthetic demonstrator [§9] (see `demonstrate`): start s + N(0, 0.1^2 I),
    one waypoint at the hole center + N(0, 0.4^2 I) (4 % of the workspace),
    goal g + N(0, 0.15^2 I); a C1 cubic-Hermite (Catmull-Rom-like) path
    through the three points, knots by chord length; a random time warp
    u = (a*z + (1-a)*minjerk(z))**gamma, a ~ U(0, 1), gamma = exp(N(0, 0.15^2));
    i.i.d. tremor N(0, 0.02^2) per sample; 80..300 samples per demo.
  * GP mapping [§4]: one GP per weight, SE kernel exp(-alpha |e-e'|^2),
    alpha = 1e-3, heteroscedastic noise diag(max(var, 1e-10)), prior mean /
    variance = dataset averages (Eqs. 6-7). One Cholesky factor per weight,
    stored *packed* (row-packed lower = column-packed upper triangle) in a
    growable 1-D buffer so that appending a row is an O(M) copy plus one
    O(M^2) forward substitution (scipy.linalg.blas.dtpsv); jitter 1e-10*10^k
    up to 1e-4 on the new diagonal entry if the pivot is not positive.
    Cached per weight: L^-1 y, L^-1 1 and alpha_n = (K+S)^-1 (y - mu 1), so
    the mean query is O(M) per weight; the variance needs one forward
    substitution per weight.
  * PRO [§3.1]: diagonal Gaussian; per iteration, per objective (start, walls,
    end): Algorithm-1 relevance from 100 samples of N(mu, 1e-5 I) as |Pearson|
    normalized by its max (z_rel = 0), 100 samples of N(mu, diag(var*f)),
    rewards exp(-20 (o - min o)), Eq. 4 with the old mean, Eq. 5, floor 1e-10;
    at most 200 iterations; converged when, for every non-skipped objective,
    max - min of all sampled values of its last 5 non-skipped iterations
    <= 1e-3.
  * Random streams: numpy Generator(PCG64(SeedSequence([seed, purpose, i]))),
    purposes: demos, env sequence, PRO run i; held-out set from the fixed
    held_out_seed 12345.

Usage:
  OPENBLAS_NUM_THREADS=1 python3 particle_experiment.py [--iterations K] [--seed S]
  python3 particle_experiment.py --pro-only N [--seed S]
"""
import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy.linalg.blas import dtpsv  # noqa: E402

# ---------------------------------------------------------------- constants
T = 200
NB = 10
D = 2
NW = D * NB
WIDTH = 0.7 / (NB - 1)
RIDGE = 1e-6
START = np.array([0.5, 5.0])
BETA = 20.0
S_SAMPLES = 100
S_REL = 100
SIGMA_REL2 = 1e-5
MAX_ITERS = 200
EPSILON = 1e-3
VAR_FLOOR = 1e-10
ALPHA = 1e-3
N_DEMO_ENVS = 30
DEMOS_PER_ENV = 3
HELD_OUT = 200
HELD_OUT_SEED = 12345
TOL = 0.1

P_DEMO, P_ENV, P_PRO, P_HELD, P_PROONLY = 1, 2, 3, 4, 5


def stream(seed, purpose, index=0):
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, purpose, index])))


# ---------------------------------------------------------------- basis / fit
def make_basis(T=T, N=NB, b=WIDTH):
    z = np.arange(T) / (T - 1)
    c = np.linspace(0.0, 1.0, N)
    g = np.exp(-((z[:, None] - c[None, :]) ** 2) / (2 * b * b))
    return g / g.sum(axis=1, keepdims=True)


PHI = make_basis()  # T x NB
PHI_T = np.ascontiguousarray(PHI.T)  # NB x T
_FIT = np.linalg.solve(PHI.T @ PHI + RIDGE * np.eye(NB), PHI.T)  # NB x T


def resample(demo, T=T):
    n = demo.shape[0]
    src = np.arange(n) / (n - 1)
    dst = np.arange(T) / (T - 1)
    return np.stack([np.interp(dst, src, demo[:, d]) for d in range(demo.shape[1])], axis=1)


def fit_weights(traj):
    """traj: T x D -> DoF-major weight vector (D*N)."""
    return (_FIT @ traj).T.reshape(-1)


def trajectories(W):
    """W: (S, D*N) -> x, y arrays of shape (S, T)."""
    return W[:, :NB] @ PHI_T, W[:, NB:] @ PHI_T


# ---------------------------------------------------------------- environment
def sample_envs(rng, n):
    xc = rng.uniform(2.0, 8.0, n)
    yc = rng.uniform(1.0, 9.0, n)
    xg = rng.uniform(0.0, 1.0, n) * (10.0 - (xc + 1.5)) + xc + 1.5
    yg = rng.uniform(0.0, 10.0, n)
    return np.stack([xc, yc, xg, yg], axis=1)


def signed_distance(x, y, xc, yc):
    """Vectorized SPEC §8.3 signed distance (any broadcastable shapes)."""
    xl, xr, yl, yh = xc - 1.0, xc + 1.0, yc - 1.0, yc + 1.0
    in_hole = (y > yl) & (y < yh)
    dyl = y - yl
    dyh = y - yh
    corner_l = np.sqrt(np.minimum(dyl * dyl, dyh * dyh) + (x - xl) ** 2)
    corner_r = np.sqrt(np.minimum(dyl * dyl, dyh * dyh) + (x - xr) ** 2)
    left = np.where(in_hole, corner_l, xl - x)
    right = np.where(in_hole, corner_r, x - xr)
    inside = np.where(y >= yh, -dyh, np.where(y <= yl, dyl, np.minimum(-dyh, dyl)))
    return np.where(x <= xl, left, np.where(x >= xr, right, inside))


def make_objectives(env):
    xc, yc, xg, yg = env

    def o_start(x, y):
        return np.hypot(x[:, 0] - START[0], y[:, 0] - START[1])

    def o_walls(x, y):
        return -signed_distance(x, y, xc, yc).min(axis=1)

    def o_end(x, y):
        return np.hypot(x[:, -1] - xg, y[:, -1] - yg)

    return [o_start, o_walls, o_end]


def metrics(W, envs):
    """Pre-optimization metrics of mean weight vectors W (n, NW) in envs (n, 4)."""
    x, y = trajectories(W)
    se = np.hypot(x[:, 0] - START[0], y[:, 0] - START[1])
    ee = np.hypot(x[:, -1] - envs[:, 2], y[:, -1] - envs[:, 3])
    cl = signed_distance(x, y, envs[:, 0:1], envs[:, 1:2]).min(axis=1)
    ok = (se <= TOL) & (ee <= TOL) & (cl >= 0.0)
    return se, ee, cl, ok


# ---------------------------------------------------------------- demonstrator
def _hermite(p, m, u, knots):
    """C1 cubic Hermite through points p (K, 2) with tangents m at knots."""
    seg = np.clip(np.searchsorted(knots, u, side="right") - 1, 0, len(knots) - 2)
    h = knots[seg + 1] - knots[seg]
    t = ((u - knots[seg]) / h)[:, None]
    h = h[:, None]
    t2, t3 = t * t, t * t * t
    return ((2 * t3 - 3 * t2 + 1) * p[seg] + (t3 - 2 * t2 + t) * h * m[seg]
            + (-2 * t3 + 3 * t2) * p[seg + 1] + (t3 - t2) * h * m[seg + 1])


def demonstrate(env, rng):
    xc, yc, xg, yg = env
    p0 = START + rng.normal(0.0, 0.1, 2)
    p1 = np.array([xc, yc]) + rng.normal(0.0, 0.4, 2)
    p2 = np.array([xg, yg]) + rng.normal(0.0, 0.15, 2)
    p = np.stack([p0, p1, p2])
    c1, c2 = np.linalg.norm(p1 - p0), np.linalg.norm(p2 - p1)
    u1 = c1 / (c1 + c2)
    knots = np.array([0.0, u1, 1.0])
    m = np.stack([(p1 - p0) / u1, (p2 - p0), (p2 - p1) / (1.0 - u1)])
    n = int(rng.integers(80, 301))
    z = np.arange(n) / (n - 1)
    a = rng.uniform()
    gamma = np.exp(rng.normal(0.0, 0.15))
    mj = 10 * z**3 - 15 * z**4 + 6 * z**5
    u = np.clip(a * z + (1 - a) * mj, 0.0, 1.0) ** gamma
    path = _hermite(p, m, u, knots)
    return path + rng.normal(0.0, 0.02, path.shape)


def initial_dataset(seed):
    rng = stream(seed, P_DEMO)
    envs = sample_envs(rng, N_DEMO_ENVS)
    means, varis, clips = [], [], []
    for e in envs:
        ws = []
        for _ in range(DEMOS_PER_ENV):
            traj = resample(demonstrate(e, rng))
            clips.append(signed_distance(traj[:, 0], traj[:, 1], e[0], e[1]).min() < 0)
            ws.append(fit_weights(traj))
        ws = np.array(ws)
        means.append(ws.mean(axis=0))
        varis.append(ws.var(axis=0))  # divisor = number of demos
    return envs, np.array(means), np.maximum(np.array(varis), VAR_FLOOR), float(np.mean(clips))


# ---------------------------------------------------------------- GP mapping
class GPMapping:
    """One GP per weight; packed lower Cholesky factor per weight, appendable."""

    def __init__(self, envs, means, varis, capacity=None):
        M, E = envs.shape
        cap = max(capacity or M, M)
        self.cap = cap
        self.M = 0
        self.E = np.zeros((cap, E))
        self.Y = np.zeros((cap, NW))
        self.V = np.zeros((cap, NW))
        self.Lp = np.zeros((NW, cap * (cap + 1) // 2))  # row-packed lower factors
        self.zy = np.zeros((NW, cap))  # L^-1 y
        self.z1 = np.zeros((NW, cap))  # L^-1 1
        self.jitter_events = 0
        varis = np.maximum(varis, VAR_FLOOR)
        self.E[:M], self.Y[:M], self.V[:M] = envs, means, varis
        self.M = M
        d2 = ((envs[:, None, :] - envs[None, :, :]) ** 2).sum(-1)
        K = np.exp(-ALPHA * d2)
        rows, cols = np.tril_indices(M)
        for n in range(NW):
            A = K + np.diag(varis[:, n])
            L = self._chol_jitter(A)
            self.Lp[n, : M * (M + 1) // 2] = L[rows, cols]
            self.zy[n, :M] = dtpsv(M, self.Lp[n, : M * (M + 1) // 2], means[:, n], lower=0, trans=1)
            self.z1[n, :M] = dtpsv(M, self.Lp[n, : M * (M + 1) // 2], np.ones(M), lower=0, trans=1)
        self._refresh()

    def _chol_jitter(self, A):
        try:
            return np.linalg.cholesky(A)
        except np.linalg.LinAlgError:
            pass
        for k in range(7):
            j = 1e-10 * 10.0**k
            try:
                L = np.linalg.cholesky(A + j * np.eye(A.shape[0]))
                self.jitter_events += 1
                return L
            except np.linalg.LinAlgError:
                continue
        raise RuntimeError("GP factorization failed even with jitter 1e-4")

    def _refresh(self):
        M = self.M
        self.prior_mu = self.Y[:M].mean(axis=0)
        self.prior_var = self.V[:M].mean(axis=0)
        P = M * (M + 1) // 2
        a = np.empty((M, NW))
        for n in range(NW):
            rhs = self.zy[n, :M] - self.prior_mu[n] * self.z1[n, :M]
            a[:, n] = dtpsv(M, self.Lp[n, :P], rhs, lower=0, trans=0)  # L^T a = rhs
        self.alpha_vec = a

    def _kvec(self, e):
        d = self.E[: self.M] - e
        return np.exp(-ALPHA * np.einsum("ij,ij->i", d, d))

    def infer_mean(self, e):
        return self.prior_mu + self._kvec(e) @ self.alpha_vec

    def infer_mean_many(self, envs):
        d2 = ((envs[:, None, :] - self.E[None, : self.M, :]) ** 2).sum(-1)
        return self.prior_mu + np.exp(-ALPHA * d2) @ self.alpha_vec

    def infer(self, e):
        k = self._kvec(e)
        mean = self.prior_mu + k @ self.alpha_vec
        M = self.M
        P = M * (M + 1) // 2
        q = np.empty(NW)
        for n in range(NW):
            l = dtpsv(M, self.Lp[n, :P], k, lower=0, trans=1)
            q[n] = l @ l
        var = np.maximum(1.0 + self.prior_var - q, VAR_FLOOR)
        return mean, var

    def add(self, e, mu, var):
        var = np.maximum(var, VAR_FLOOR)
        M = self.M
        if M + 1 > self.cap:
            raise RuntimeError("GP capacity exceeded")
        k = self._kvec(e)
        P = M * (M + 1) // 2
        for n in range(NW):
            l = dtpsv(M, self.Lp[n, :P], k, lower=0, trans=1)
            d2 = 1.0 + var[n] - l @ l
            if not (d2 > 0.0):
                for j in range(7):
                    d2 = 1.0 + var[n] + 1e-10 * 10.0**j - l @ l
                    if d2 > 0.0:
                        self.jitter_events += 1
                        break
                else:
                    raise RuntimeError("GP append failed even with jitter 1e-4")
            dd = np.sqrt(d2)
            self.Lp[n, P: P + M] = l
            self.Lp[n, P + M] = dd
            self.zy[n, M] = (mu[n] - l @ self.zy[n, :M]) / dd
            self.z1[n, M] = (1.0 - l @ self.z1[n, :M]) / dd
        self.E[M], self.Y[M], self.V[M] = e, mu, var
        self.M = M + 1
        self._refresh()


# ---------------------------------------------------------------- PRO
def pro(mu, var, objectives, rng, max_iters=MAX_ITERS, epsilon=EPSILON):
    """PRO (SPEC §3.1). Returns (mu, var, iterations, converged)."""
    mu = mu.copy()
    var = var.copy()
    n_obj = len(objectives)
    hist = [[] for _ in range(n_obj)]  # per objective: (min, max) of last non-skipped iters
    sd_rel = np.sqrt(SIGMA_REL2)
    it = 0
    converged = False
    for it in range(1, max_iters + 1):
        for k, obj in enumerate(objectives):
            # Algorithm 1: relevance at the current mean
            Wr = mu + sd_rel * rng.standard_normal((S_REL, NW))
            o = obj(*trajectories(Wr))
            oc = o - o.mean()
            so = oc @ oc
            if not (so > 0.0) or not np.isfinite(so):
                continue  # objective skipped this iteration
            Wc = Wr - Wr.mean(axis=0)
            sw = np.einsum("ij,ij->j", Wc, Wc)
            den = np.sqrt(sw * so)
            num = oc @ Wc
            with np.errstate(invalid="ignore", divide="ignore"):
                rho = np.where(den > 0.0, num / den, 0.0)
            f = np.abs(rho)
            f[~np.isfinite(f)] = 0.0
            fmax = f.max()
            if not (fmax > 0.0):
                continue
            f /= fmax
            # Eq. 2: sample from N(mu, diag(var * f))
            W = mu + np.sqrt(var * f) * rng.standard_normal((S_SAMPLES, NW))
            o = obj(*trajectories(W))
            R = np.exp(-BETA * (o - o.min()))
            sR = R.sum()
            if not (sR > 0.0) or not np.isfinite(sR):
                raise RuntimeError(f"objective {k}: all reward weights are 0 or not finite")
            Rn = R / sR
            new_mu = Rn @ W  # Eq. 4
            C = Rn @ (W - mu) ** 2  # Eq. 4 with the old mean
            rel = f > 0.0
            mu = np.where(rel, new_mu, mu)
            var = np.where(rel, np.maximum((1.0 - f) * var + f * C, VAR_FLOOR), var)  # Eq. 5
            h = hist[k]
            h.append((o.min(), o.max()))
            if len(h) > 5:
                h.pop(0)
        if epsilon is not None:
            active = [h for h in hist if h]
            if active and all(len(h) == 5 for h in active) and all(
                max(b for _, b in h) - min(a for a, _ in h) <= epsilon for h in active
            ):
                converged = True
                break
    return mu, var, it, converged


# ---------------------------------------------------------------- experiment
def summarize(se, ee, cl, ok):
    return {
        "success_rate": float(ok.mean()),
        "start_error": float(se.mean()),
        "end_error": float(ee.mean()),
        "clearance_mean": float(cl.mean()),
        "clearance_min": float(cl.min()),
        "collision_rate": float((cl < 0.0).mean()),
    }


def run_experiment(iterations, seed):
    tm = {}
    t_all = time.perf_counter()

    t0 = time.perf_counter()
    envs0, means0, vars0, clip_frac = initial_dataset(seed)
    tm["demos_and_fit"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    gp = GPMapping(envs0, means0, vars0, capacity=N_DEMO_ENVS + iterations)
    gp_demo = GPMapping(envs0, means0, vars0)
    tm["gp_build"] = time.perf_counter() - t0

    env_seq = sample_envs(stream(seed, P_ENV), iterations)
    t_pro = t_inf = t_add = t_met = 0.0
    solved = unsolved = 0
    pro_iters = []
    pro_conv = 0
    pre = np.empty((iterations, 4))  # start, end, clearance, success (GPR+PRO pre-opt)
    for i in range(iterations):
        e = env_seq[i]
        t0 = time.perf_counter()
        mu0, var0 = gp.infer(e)
        t1 = time.perf_counter()
        se, ee, cl, ok = metrics(mu0[None, :], e[None, :])
        pre[i] = se[0], ee[0], cl[0], ok[0]
        t2 = time.perf_counter()
        mu, var, its, conv = pro(mu0, var0, make_objectives(e), stream(seed, P_PRO, i))
        t3 = time.perf_counter()
        se, ee, cl, ok = metrics(mu[None, :], e[None, :])
        t4 = time.perf_counter()
        pro_iters.append(its)
        pro_conv += int(conv)
        if ok[0]:
            solved += 1
            gp.add(e, mu, var)
        else:
            unsolved += 1
        t5 = time.perf_counter()
        t_inf += t1 - t0
        t_met += (t2 - t1) + (t4 - t3)
        t_pro += t3 - t2
        t_add += t5 - t4
    tm["pro"] = t_pro
    tm["gp_infer"] = t_inf
    tm["gp_add"] = t_add
    tm["loop_metrics"] = t_met

    # GPR-only baseline on the same environment sequence (mean only is needed)
    t0 = time.perf_counter()
    base = [gp_demo.infer_mean(e) for e in env_seq]
    bse, bee, bcl, bok = metrics(np.array(base).reshape(-1, NW), env_seq)
    tm["gpr_only_infer"] = time.perf_counter() - t0

    # Held-out evaluation (same set for both methods; inferred means, no PRO)
    t0 = time.perf_counter()
    held = sample_envs(stream(HELD_OUT_SEED, P_HELD), HELD_OUT)
    w_pro = np.array([gp.infer_mean(e) for e in held])
    w_gpr = np.array([gp_demo.infer_mean(e) for e in held])
    h_pro = summarize(*metrics(w_pro, held))
    h_gpr = summarize(*metrics(w_gpr, held))
    tm["held_out"] = time.perf_counter() - t0

    seconds = time.perf_counter() - t_all
    tm["other"] = seconds - sum(tm.values())
    last = slice(max(0, iterations - 100), iterations)
    return {
        "experiment": "particle (NumPy baseline)",
        "iterations": iterations,
        "seed": seed,
        "seconds": seconds,
        "solved": solved,
        "unsolved": unsolved,
        "dataset_size": gp.M,
        "gp_jitter_events": gp.jitter_events,
        "demo_clip_fraction": clip_frac,
        "pro_iterations_mean": float(np.mean(pro_iters)) if pro_iters else 0.0,
        "pro_converged_fraction": pro_conv / max(1, iterations),
        "loop_pre_opt_success_gpr_pro_last100": float(pre[last, 3].mean()) if iterations else 0.0,
        "loop_pre_opt_success_gpr_only_last100": float(bok[last].mean()) if iterations else 0.0,
        "gpr_pro": h_pro,
        "gpr_only": h_gpr,
        "timing_seconds": tm,
        "numpy": np.__version__,
        "blas_threads_env": {v: os.environ.get(v) for v in
                             ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
                              "OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")},
    }


def straight_line_init(env):
    """Mean: piecewise straight line start -> hole center -> goal (uniform in
    arc length over the phase), fitted to the basis; variance 0.1 per weight."""
    pts = np.array([START, env[:2], env[2:]])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)] / seg.sum()
    z = np.arange(T) / (T - 1)
    traj = np.stack([np.interp(z, s, pts[:, d]) for d in range(D)], axis=1)
    return fit_weights(traj), np.full(NW, 0.1)


def run_pro_only(n, seed):
    env = np.array([5.0, 6.5, 8.5, 3.0])
    mu0, var0 = straight_line_init(env)
    objs = make_objectives(env)
    out = {"experiment": "pro-only (NumPy baseline)", "env": env.tolist(), "runs": n}
    for mode, eps in (("full_200", None), ("default", EPSILON)):
        ts, its, succ = [], [], []
        pro(mu0, var0, objs, stream(seed, P_PROONLY, 10**6), max_iters=5, epsilon=eps)  # warm-up
        for r in range(n):
            rng = stream(seed, P_PROONLY, r)
            t0 = time.perf_counter()
            mu, var, it, conv = pro(mu0, var0, objs, rng, epsilon=eps)
            ts.append(time.perf_counter() - t0)
            its.append(it)
            succ.append(bool(metrics(mu[None, :], env[None, :])[3][0]))
        out[mode] = {
            "median_seconds": float(np.median(ts)),
            "min_seconds": float(np.min(ts)),
            "max_seconds": float(np.max(ts)),
            "iterations": its,
            "success": float(np.mean(succ)),
        }
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--iterations", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--pro-only", type=int, default=None, metavar="N")
    a = ap.parse_args(argv)
    if a.pro_only is not None:
        res = run_pro_only(a.pro_only, a.seed)
    else:
        res = run_experiment(a.iterations, a.seed)
    json.dump(res, sys.stdout, indent=2)
    print()


if __name__ == "__main__":
    main()
