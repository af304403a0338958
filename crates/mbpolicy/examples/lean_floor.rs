//! How fast the flat scan's decision could be if it were written as one lean function: a
//! measurement, not part of the crate. `cargo run --release -p mbpolicy --example lean_floor`
//! (optional: `same-state` to keep every query in one Q state, then a database size, 200 by
//! default) builds the bench's GG policy, re-implements its decision for that one shape (six
//! dimensions, no features, five labels, N = 3, four outcome values) with the same layout,
//! the same AVX-512 pre-filter and error bound, the same phases and exact keys, but no
//! generality (fixed arrays, one function, rows kept as (position, g²) pairs), checks that it
//! answers every query exactly as the policy does, then times the two alternately in CPU time.
//!
//! On the Zen 4 host it executed 38-44 % fewer instructions than the policy in one Q state and
//! was only about a fifth faster (PERFORMANCE.md, "A lean decision"): the figure that says
//! how far rewriting, rather than a different computation, can take the 200-point decision.
//! Needs x86-64 Linux with AVX-512F.

#![allow(clippy::needless_range_loop)] // Fixed six-dimension loops read best indexed.

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[path = "../benches/common/mod.rs"]
#[allow(dead_code)]
mod common;

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
mod lean {
    use super::common;
    use mbpolicy::{Decision, Params, PointId, Policy, Query, StateKey};
    use std::arch::x86_64::*;
    use std::collections::HashMap;
    use std::hint::black_box;

    const W: usize = 16;
    const DIM: usize = 6;
    const LABELS: usize = 5;
    const OUT: usize = 4;

    #[derive(Clone, Copy)]
    #[repr(C, align(64))]
    struct Wide([f32; W]);

    #[derive(Clone, Copy)]
    #[repr(C, align(64))]
    struct Row([f64; 8]);

    /// The same multiplicative hash as the Q table's.
    #[derive(Default)]
    struct KeyHasher(u64);
    impl std::hash::Hasher for KeyHasher {
        fn finish(&self) -> u64 {
            self.0
        }
        fn write(&mut self, bytes: &[u8]) {
            for &b in bytes {
                self.write_u64(b as u64);
            }
        }
        fn write_u64(&mut self, v: u64) {
            self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        }
    }

    #[derive(Default, Debug, Clone, Copy)]
    struct Entry {
        key: f64,
        d2: f64,
        g2: f64,
        id: u32,
    }

    /// What a decision returns: the policy's `Decision` in fixed arrays.
    #[derive(Default, Debug)]
    struct Answer {
        label: u8,
        n: usize,
        nb: [Entry; 3],
        weight: [f64; 3],
        kernel: [f64; 3],
        /// distance, scale, scaled distance
        dist: [[f64; 3]; 3],
        outcome: [f64; OUT],
    }

    struct Lean {
        /// Per label, its first and one-past-last sixteen-point block.
        ranges: [(usize, usize); LABELS],
        x32: Vec<Wide>,
        nx32: Vec<Wide>,
        lower: Vec<Wide>,
        rows: Vec<Row>,
        g2: Vec<f64>,
        perm: Vec<u32>,
        pos: Vec<u32>,
        w: [f64; DIM],
        outcomes: Vec<[f64; OUT]>,
        q_rows: HashMap<u64, Vec<(u32, f64)>, std::hash::BuildHasherDefault<KeyHasher>>,
        touched: Vec<u32>,
        current: Option<StateKey>,
        cand: Vec<u32>,
        abs_max: [f64; DIM],
        nx_max: f64,
        delta: f64,
    }

    fn f32_up(x: f64) -> f32 {
        let f = x as f32;
        f32::from_bits(f.to_bits() + ((f as f64) < x) as u32)
    }

    fn exp_or_underflow(x: f64) -> f64 {
        if x < -746.0 { 0.0 } else { x.exp() }
    }

    impl Lean {
        fn new(p: &Policy) -> Self {
            let db = p.database();
            let n = db.len();
            let mut by_label: Vec<Vec<u32>> = vec![Vec::new(); LABELS];
            for i in 0..n {
                by_label[db.label(PointId(i as u32)) as usize].push(i as u32);
            }
            let mut perm = Vec::new();
            let mut ranges = [(0, 0); LABELS];
            for (l, ids) in by_label.iter().enumerate() {
                let s = perm.len() / W;
                perm.extend_from_slice(ids);
                perm.resize(perm.len().div_ceil(W) * W, u32::MAX);
                ranges[l] = (s, perm.len() / W);
            }
            let blocks = perm.len() / W;
            let mut w = [0.0; DIM];
            w.copy_from_slice(db.schema().weights());
            let mut x32 = vec![Wide([0.0; W]); blocks * DIM];
            let mut nx32 = vec![Wide([0.0; W]); blocks];
            let mut rows = vec![Row([0.0; 8]); perm.len()];
            let mut g2 = vec![f64::NAN; perm.len()];
            let mut pos = vec![u32::MAX; n];
            let (mut abs_max, mut nx_max) = ([0.0f64; DIM], 0.0f64);
            for (p, &id) in perm.iter().enumerate() {
                if id == u32::MAX {
                    continue;
                }
                pos[id as usize] = p as u32;
                g2[p] = 1.0;
                let x = db.continuous(PointId(id));
                let mut nx = 0.0;
                for j in 0..DIM {
                    rows[p].0[j] = x[j];
                    nx += w[j] * (x[j] * x[j]);
                    abs_max[j] = abs_max[j].max(x[j].abs());
                    x32[(p / W) * DIM + j].0[p % W] = x[j] as f32;
                }
                nx32[p / W].0[p % W] = nx as f32;
                nx_max = nx_max.max(nx);
            }
            let outcomes = (0..n)
                .map(|i| {
                    let mut y = [0.0; OUT];
                    y.copy_from_slice(db.outcome(PointId(i as u32)));
                    y
                })
                .collect();
            let params: Params = *p.params();
            let mut q_rows: HashMap<u64, Vec<(u32, f64)>, _> = HashMap::default();
            for s in p.q_table().states() {
                let row = p.q_table().row(s).iter().map(|e| {
                    let g = params.scale_factor(e.value);
                    (pos[e.point.index()], g * g)
                });
                q_rows.insert(s.0, row.collect());
            }
            Lean {
                ranges,
                lower: vec![Wide([0.0; W]); blocks],
                x32,
                nx32,
                rows,
                g2,
                perm,
                pos,
                w,
                outcomes,
                q_rows,
                touched: Vec::with_capacity(64),
                current: None,
                cand: vec![0; blocks * W + W],
                abs_max,
                nx_max,
                delta: params.delta,
            }
        }

        /// d², g² and the key of position `p`, in the reference's order of operations.
        #[inline(always)]
        fn exact(&self, p: usize, q: &[f64; DIM]) -> Entry {
            let x = &self.rows[p].0;
            let mut acc = 0.0;
            for j in 0..DIM {
                let t = x[j] - q[j];
                acc += self.w[j] * (t * t);
            }
            let g2 = self.g2[p];
            Entry {
                key: acc * g2,
                d2: acc,
                g2,
                id: self.perm[p],
            }
        }

        /// Positions of blocks `bs..be` whose lower bound is at most `t`, into `cand`.
        #[inline(always)]
        fn collect(&mut self, bs: usize, be: usize, t: __m512) -> usize {
            // SAFETY (the intrinsics): `decide` runs only where AVX-512F was detected; block b
            // of `lower` exists for b < be, and `cand` has sixteen slots past every position.
            unsafe {
                let lanes = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
                let out = self.cand.as_mut_ptr();
                let mut n = 0;
                for b in bs..be {
                    let m = _mm512_cmp_ps_mask::<_CMP_LE_OQ>(
                        _mm512_load_ps(self.lower[b].0.as_ptr()),
                        t,
                    );
                    let at = _mm512_add_epi32(_mm512_set1_epi32((b * W) as i32), lanes);
                    _mm512_storeu_si512(out.add(n).cast(), _mm512_maskz_compress_epi32(m, at));
                    n += m.count_ones() as usize;
                }
                n
            }
        }

        #[target_feature(enable = "avx512f,popcnt")]
        fn decide(
            &mut self,
            q: &[f64; DIM],
            state: StateKey,
            excluded: u32,
            labels: u8,
            out: &mut Answer,
        ) -> bool {
            const DOWN: i32 = _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC;
            const UP: i32 = _MM_FROUND_TO_POS_INF | _MM_FROUND_NO_EXC;
            if q.iter().any(|v| !v.is_finite()) || excluded as usize >= self.pos.len() {
                return false;
            }
            if self.current != Some(state) {
                for &p in &self.touched {
                    self.g2[p as usize] = 1.0;
                }
                self.touched.clear();
                if let Some(row) = self.q_rows.get(&state.0) {
                    for &(p, g) in row {
                        self.g2[p as usize] = g;
                        self.touched.push(p);
                    }
                }
                self.current = Some(state);
            }
            let ep = self.pos[excluded as usize] as usize;
            let saved = std::mem::replace(&mut self.g2[ep], f64::NAN);
            // The crate's error bound of the f32 form (`Flat::prefilter_error`), no features.
            let (mut wq2, mut spread, mut tiny) = ([0.0; DIM], [0.0; DIM], [0.0; DIM]);
            for j in 0..DIM {
                let c = 2.0 * self.w[j] * q[j].abs();
                wq2[j] = self.w[j] * (q[j] * q[j]);
                spread[j] = c * self.abs_max[j];
                tiny[j] = self.abs_max[j] + c;
            }
            let sum6 = |v: &[f64; DIM]| ((v[0] + v[1]) + (v[2] + v[3])) + (v[4] + v[5]);
            let cq = sum6(&wq2);
            let s = self.nx_max + (cq + sum6(&spread));
            let err = (5.960464477539063e-8 * 28.0 * s
                + 1.401298464324817e-45 * (28.0 + sum6(&tiny)))
                * 1.0001;
            // SAFETY (the intrinsics): AVX-512F is enabled for this function; every block
            // index is below the end of its label's run.
            let (label, top, count) = unsafe {
                let mut cb = [_mm512_setzero_ps(); DIM];
                for j in 0..DIM {
                    cb[j] = _mm512_set1_ps((-2.0 * (self.w[j] * q[j])) as f32);
                }
                let c_lo = _mm512_set1_ps(_mm_cvtss_f32(_mm_cvt_roundsd_ss::<DOWN>(
                    _mm_setzero_ps(),
                    _mm_set_sd(cq - err),
                )));
                let c_hi = _mm512_set1_ps(f32_up((cq + err) * (1.0 + f32::EPSILON as f64)));
                let up_factor = _mm512_set1_ps(1.0 + f32::EPSILON);
                let least = _mm512_set1_ps(f32::MIN_POSITIVE);
                let largest = _mm512_set1_ps(f32::MAX);
                let inf = _mm512_set1_ps(f32::INFINITY);
                let (mut his, mut los, mut t1) = ([inf; LABELS], [inf; LABELS], inf);
                let xs = self.x32.as_ptr() as *const f32;
                let nx = self.nx32.as_ptr() as *const f32;
                let g2 = self.g2.as_ptr();
                let lower = self.lower.as_mut_ptr() as *mut f32;
                let mut left = labels;
                while left != 0 {
                    let l = left.trailing_zeros() as usize;
                    left &= left - 1;
                    let (bs, be) = self.ranges[l];
                    let (mut hi_min, mut lo_min) = (inf, inf);
                    for b in bs..be {
                        let xb = xs.add(b * DIM * W);
                        let mut acc = _mm512_load_ps(nx.add(b * W));
                        for j in 0..DIM {
                            acc = _mm512_fmadd_ps(_mm512_load_ps(xb.add(j * W)), cb[j], acc);
                        }
                        let g0 = _mm512_cvt_roundpd_ps::<DOWN>(_mm512_loadu_pd(g2.add(b * W)));
                        let g1 = _mm512_cvt_roundpd_ps::<DOWN>(_mm512_loadu_pd(g2.add(b * W + 8)));
                        let glo = _mm512_castpd_ps(_mm512_insertf64x4::<1>(
                            _mm512_castpd256_pd512(_mm256_castps_pd(g0)),
                            _mm256_castps_pd(g1),
                        ));
                        let saturated = _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(glo, largest);
                        let gmax = _mm512_mask_mov_ps(_mm512_max_ps(least, glo), saturated, inf);
                        let lo = _mm512_mul_round_ps::<DOWN>(
                            _mm512_add_round_ps::<DOWN>(acc, c_lo),
                            glo,
                        );
                        let hi = _mm512_mul_round_ps::<UP>(
                            _mm512_fmadd_round_ps::<UP>(acc, up_factor, c_hi),
                            gmax,
                        );
                        _mm512_store_ps(lower.add(b * W), lo);
                        hi_min = _mm512_min_ps(hi, hi_min);
                        lo_min = _mm512_min_ps(lo, lo_min);
                    }
                    (his[l], los[l]) = (hi_min, lo_min);
                    t1 = _mm512_min_ps(hi_min, t1);
                }
                let t1 = _mm512_set1_ps(_mm512_reduce_min_ps(t1));
                let mut with_candidates = 0u8;
                let mut left = labels;
                while left != 0 {
                    let l = left.trailing_zeros();
                    left &= left - 1;
                    if _mm512_cmp_ps_mask::<_CMP_LE_OQ>(los[l as usize], t1) != 0 {
                        with_candidates |= 1 << l;
                    }
                }
                if with_candidates == 0 {
                    self.g2[ep] = saved;
                    return false;
                }
                let label = if with_candidates.count_ones() == 1 {
                    with_candidates.trailing_zeros() as usize
                } else {
                    let mut best = (f64::INFINITY, u32::MAX, 0usize);
                    let mut left = with_candidates;
                    while left != 0 {
                        let l = left.trailing_zeros() as usize;
                        left &= left - 1;
                        let (bs, be) = self.ranges[l];
                        for i in 0..self.collect(bs, be, t1) {
                            let e = self.exact(self.cand[i] as usize, q);
                            if e.key < best.0 || (e.key == best.0 && e.id < best.1) {
                                best = (e.key, e.id, l);
                            }
                        }
                    }
                    best.2
                };
                // Phase 2's bound: the third smallest lane minimum of the upper bounds.
                let his_l = his[label];
                let mut v = _mm512_mask_mov_ps(
                    his_l,
                    _mm512_cmp_ps_mask::<_CMP_UNORD_Q>(his_l, his_l),
                    inf,
                );
                let (mut counted, mut bound) = (0u32, f32::INFINITY);
                for _ in 0..3 {
                    let m = _mm512_reduce_min_ps(v);
                    if m == f32::INFINITY {
                        break;
                    }
                    let eq = _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(v, _mm512_set1_ps(m));
                    counted += eq.count_ones();
                    if counted >= 3 {
                        bound = m;
                        break;
                    }
                    v = _mm512_mask_mov_ps(v, eq, inf);
                }
                let (bs, be) = self.ranges[label];
                let found = self.collect(bs, be, _mm512_set1_ps(bound));
                let before =
                    |a: &Entry, b: &Entry| a.key < b.key || (a.key == b.key && a.id < b.id);
                let mut top = [Entry {
                    key: f64::INFINITY,
                    d2: 0.0,
                    g2: 1.0,
                    id: u32::MAX,
                }; 3];
                let (mut count, mut t) = (0usize, bound);
                for i in 0..found {
                    let p = self.cand[i] as usize;
                    if self.lower[p / W].0[p % W] > t {
                        continue;
                    }
                    let e = self.exact(p, q);
                    if count == 3 && !before(&e, &top[2]) {
                        continue;
                    }
                    let mut k = count.min(2);
                    while k > 0 && before(&e, &top[k - 1]) {
                        top[k] = top[k - 1];
                        k -= 1;
                    }
                    top[k] = e;
                    count = (count + 1).min(3);
                    if count == 3 {
                        t = f32_up(top[2].key).min(bound);
                    }
                }
                (label, top, count)
            };
            self.g2[ep] = saved;
            // Equation 1, as `fill_decision` computes it.
            let k0 = top[0].key;
            let kernel0 = exp_or_underflow(-k0 / self.delta);
            let (mut sum, mut w) = (0.0, [0.0; 3]);
            for i in 0..count {
                w[i] = if i == 0 || top[i].key == k0 {
                    1.0
                } else {
                    exp_or_underflow(-(top[i].key - k0) / self.delta)
                };
                sum += w[i];
                out.kernel[i] = kernel0 * w[i];
                out.dist[i] = [top[i].d2.sqrt(), top[i].g2.sqrt(), top[i].key.sqrt()];
            }
            let inv = 1.0 / sum;
            let mut y = [0.0; OUT];
            for i in 0..count {
                w[i] *= inv;
                for (o, &v) in y.iter_mut().zip(&self.outcomes[top[i].id as usize]) {
                    *o += w[i] * v;
                }
            }
            (out.label, out.n, out.nb, out.weight, out.outcome) = (label as u8, count, top, w, y);
            true
        }
    }

    fn cpu_ns() -> u128 {
        let mut t = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `t` is a valid timespec for the call to fill.
        unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
        t.tv_sec as u128 * 1_000_000_000 + t.tv_nsec as u128
    }

    pub fn run() {
        if !std::arch::is_x86_feature_detected!("avx512f") {
            eprintln!(
                "lean_floor: this CPU has no AVX-512F, which the lean decision is written for"
            );
            return;
        }
        let args: Vec<String> = std::env::args().skip(1).collect();
        let same = args.iter().any(|a| a == "same-state");
        let n = args.iter().find_map(|a| a.parse().ok()).unwrap_or(200usize);
        let (mut policy, mut qs) = common::gg(n, 512, 42);
        if same {
            let s0 = qs[0].state;
            qs.iter_mut().for_each(|b| b.state = s0);
        }
        let mut lean = Lean::new(&policy);
        let labels = common::applicable();
        let mask = labels.iter().fold(0u8, |m, l| m | 1 << l);
        let (mut out, mut answer) = (Decision::default(), Answer::default());
        let mut differ = 0;
        for b in &qs {
            let q = Query::new(&b.x, &[], b.state)
                .applicable(labels)
                .excluding(&b.excluded);
            let want = policy.decide_into(&q, &mut out).unwrap_or(false);
            // SAFETY: AVX-512F was detected above.
            let got = unsafe { lean.decide(&b.x, b.state, b.excluded[0].0, mask, &mut answer) };
            let same_answer = want == got
                && (!want
                    || (out.label == answer.label
                        && out.neighbours.len() == answer.n
                        && out.neighbours.iter().zip(0..answer.n).all(|(nb, i)| {
                            nb.point.0 == answer.nb[i].id
                                && nb.distance == answer.dist[i][0]
                                && nb.scale == answer.dist[i][1]
                                && nb.scaled_distance == answer.dist[i][2]
                                && nb.kernel == answer.kernel[i]
                                && nb.weight == answer.weight[i]
                        })
                        && out.outcome[..] == answer.outcome[..]));
            differ += usize::from(!same_answer);
        }
        if differ > 0 {
            eprintln!(
                "lean_floor: {differ} of {} answers differ from the policy's",
                qs.len()
            );
            std::process::exit(1);
        }
        println!(
            "the lean decision answers all {} queries as the policy does",
            qs.len()
        );
        for _ in 0..3 {
            let mut line = String::new();
            for lean_side in [false, true] {
                let mut best = f64::INFINITY;
                for _ in 0..3 {
                    let (t0, mut count, mut i) = (cpu_ns(), 0usize, 0usize);
                    loop {
                        for _ in 0..256 {
                            let b = &qs[i % qs.len()];
                            i += 1;
                            if lean_side {
                                // SAFETY: AVX-512F was detected above.
                                black_box(unsafe {
                                    lean.decide(
                                        black_box(&b.x),
                                        b.state,
                                        b.excluded[0].0,
                                        mask,
                                        &mut answer,
                                    )
                                });
                            } else {
                                let q = Query::new(&b.x, &[], b.state)
                                    .applicable(labels)
                                    .excluding(&b.excluded);
                                black_box(
                                    policy.decide_into(black_box(&q), &mut out).unwrap_or(false),
                                );
                            }
                        }
                        count += 256;
                        let spent = cpu_ns().saturating_sub(t0);
                        if spent >= 250_000_000 {
                            best = best.min(spent as f64 / count as f64);
                            break;
                        }
                    }
                }
                let who = if lean_side { "lean" } else { "policy" };
                line += &format!("{who} {best:.1} ns   ");
            }
            println!(
                "gg n = {n}{}: {line}",
                if same { " (one state)" } else { "" }
            );
        }
    }
}

fn main() {
    #[cfg(all(target_arch = "x86_64", target_os = "linux"))]
    lean::run();
    #[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
    eprintln!("lean_floor: needs x86-64 Linux");
}
