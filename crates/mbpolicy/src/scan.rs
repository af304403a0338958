//! The flat scan for small databases: every applicable point's distance computed once per
//! decision, in whole vectors, into a reused buffer.
//!
//! Why a scan beats the trees below about three thousand points: a tree pays for node bounds,
//! a stack and two searches (the shared tree, then the chosen label's), while the scan pays a
//! few vector operations per sixteen points and nothing else. Points are stored grouped by
//! label (ids ascending inside a label), each label's run starting on a multiple of [`WIDE`],
//! so the label mask is a choice of runs, ties on the key resolve to the lowest position
//! (= lowest id), and phase 2 (the N nearest of the chosen label) reads what phase 1 already
//! computed.
//! The scale factors g² are kept per position with the Q row of the current state; excluded
//! and masked points get a NaN g² or key, which never wins a comparison.
//!
//! Two passes, one result. The pre-filter ([`Flat::search_prefiltered`]) computes d² in its
//! expanded form in f32, one FMA per dimension, with rigorous lower and upper bounds of every
//! key (directed rounding on AVX-512, slack for rounding to nearest on AVX2 with FMA), and
//! computes the exact f64 key only for the few points the bounds cannot rule out; the exact
//! pass (point masks, magnitudes beyond the pre-filter's range, CPUs with neither instruction
//! set) computes every exact key. Every exact d² uses the same IEEE
//! operations in the same order as [`crate::Schema::squared_distance`], so results are
//! bit-identical to the reference.

use crate::database::{Database, LabelSet, MAX_LABELS, PointId};
use crate::index::{Entry, Tops};
use crate::memory::Aligned;
use crate::qtable::{QTable, StateKey};

/// Points per vector block (eight f64: one AVX-512 register, two AVX2 ones).
pub(crate) const LANES: usize = 8;

type Block = [f64; LANES];

/// Points per block of the f32 pre-filter (sixteen f32: one AVX-512 register). Label runs
/// start on a multiple of it, so a wide block is two f64 blocks of one label.
pub(crate) const WIDE: usize = 16;

type Wide = [f32; WIDE];

/// Magnitudes (coordinates, weights, Σ w x², S) up to which the f32 pre-filter's error bound
/// holds (2¹⁰⁰): they keep every partial sum far from f32's overflow.
const PREFILTER_RANGE: f64 = 1.2676506002282294e30;

/// Largest database scanned flat with the f32 pre-filter; above it the trees are faster.
/// Measured with `decide_cpu` (flat against `trees`, arrays on cache lines): on a Xeon with
/// AVX-512 the two cross near 4 200 points in GG (3 000: 1.36 against 1.73 µs; 4 000: 1.73
/// against 1.78 µs; 5 000: 2.10 against 1.97 µs) and near 5 000 in LG (4 000: 1.94 against
/// 2.33 µs); with AVX2 near 6 000 on an EPYC Zen 3.
pub(crate) const FLAT_LIMIT: usize = 4096;

/// [`FLAT_LIMIT`] on a CPU whose AVX2 runs every 256-bit operation as two 128-bit halves
/// ([`avx2_at_half_width`]): measured with `decide_cpu` on an EPYC of the first Zen generation,
/// three or four alternating runs each, flat against `trees`, GG 1 500 points 2.24-2.30 against
/// 2.71-2.76 µs, 2 000 2.70-2.78 against 2.81-2.84 µs, 2 500 3.17-3.38 against 2.96-3.20 µs,
/// 4 000 4.67-5.07 against 3.03-3.28 µs; LG alike (2 000: 3.38-3.73 against 3.48-3.59 µs).
pub(crate) const HALF_WIDTH_FLAT_LIMIT: usize = 2048;

/// The largest database this CPU scans flat: [`HALF_WIDTH_FLAT_LIMIT`] where AVX2 runs at half
/// width, else [`FLAT_LIMIT`]. Both structures give bit-identical answers, so the choice
/// changes only the time a decision takes, never a result. Asked once per process: CPUID
/// traps to the hypervisor in a VM.
pub(crate) fn flat_limit() -> usize {
    static LIMIT: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *LIMIT.get_or_init(detect_flat_limit)
}

fn detect_flat_limit() -> usize {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::__cpuid;
        // SAFETY: every x86-64 CPU has CPUID and leaves 0 and 1. The intrinsic is safe in
        // recent Rust releases; the block keeps the crate building on older toolchains.
        #[allow(unused_unsafe)]
        let (v, signature) = unsafe { (__cpuid(0), __cpuid(1).eax) };
        let mut vendor = [0u8; 12];
        for (chunk, reg) in vendor.chunks_exact_mut(4).zip([v.ebx, v.edx, v.ecx]) {
            chunk.copy_from_slice(&reg.to_le_bytes());
        }
        if Isa::current() == Some(Isa::Avx2) && avx2_at_half_width(&vendor, signature) {
            return HALF_WIDTH_FLAT_LIMIT;
        }
    }
    FLAT_LIMIT
}

/// Whether the CPU of this CPUID vendor string and leaf-1 signature executes 256-bit AVX2
/// operations as two 128-bit halves: AMD's first Zen generation (Zen and Zen+, family 17h
/// below model 30h; Zen 2 from model 30h on has full-width units) and Hygon's family 18h,
/// built on it.
fn avx2_at_half_width(vendor: &[u8; 12], signature: u32) -> bool {
    let base_family = (signature >> 8) & 0xF;
    let family = if base_family == 0xF {
        base_family + ((signature >> 20) & 0xFF)
    } else {
        base_family
    };
    let model = ((signature >> 4) & 0xF) | (((signature >> 16) & 0xF) << 4);
    match vendor {
        b"AuthenticAMD" => family == 0x17 && model < 0x30,
        b"HygonGenuine" => family == 0x18,
        _ => false,
    }
}

/// Largest database scanned flat without the pre-filter (a point mask, magnitudes outside its
/// range, a CPU with neither AVX-512 nor AVX2 and FMA): the exact pass computes every key,
/// and the trees overtake it near 1 000 points.
pub(crate) const EXACT_FLAT_LIMIT: usize = 1024;

/// The flat layout, its per-state scale factors and its scratch buffers.
#[derive(Debug, Clone)]
pub(crate) struct Flat {
    /// Continuous dimensions stored per block: the schema's, or 1 (a zero-weight dummy) when it
    /// has none, so blocks are never empty. Adding 0 · 0 to a d² of 0 leaves it exactly 0.
    dim: usize,
    /// Categorical features (0 for none) and the stride of their blocks (at least 1).
    k: usize,
    kstride: usize,
    /// Block → dimension → lanes: the eight points of a block are one contiguous run per
    /// dimension, so a block's d² is `dim` whole-vector steps.
    xs: Aligned<Block>,
    fs: Aligned<[u8; LANES]>,
    /// Position → point id (`u32::MAX` on padding).
    perm: Vec<u32>,
    /// Point id → position.
    pos: Vec<u32>,
    /// Per label: first and one-past-last position of its points (start on a block boundary).
    ranges: [(u32, u32); MAX_LABELS],
    weights: Vec<f64>,
    feature_weight: f64,
    /// g² by position for the cached state; NaN on padding, so padding never wins.
    g2: Aligned<Block>,
    state: Option<StateKey>,
    generation: u64,
    touched: Vec<u32>,
    /// Scratch: the query (padded like `xs`), d² and keys by position, saved g² of exclusions
    /// (with their f32 bounds when the pre-filter keeps them).
    qv: Vec<f64>,
    qfv: Vec<u8>,
    d2: Aligned<Block>,
    keys: Aligned<Block>,
    saved: Vec<(u32, f64, f32, f32)>,
    /// The instruction set the pre-filter runs on, `None` without one (see [`Isa`]).
    isa: Option<Isa>,
    /// The AVX2 pass on a CPU whose Q entries carry no f32 bounds (one that runs the AVX-512
    /// pass; only tests build such a scan): its state change rounds them from g².
    round_bounds: bool,
    /// The AVX2 pre-filter's bounds of g² by position in wide blocks (the AVX-512 pass rounds
    /// `g2` itself): G⁻ ≤ g² · (1 − 2⁻²¹) ([`g2_lower`]) and G⁺ = fl↑(g²), NaN
    /// on padding and for excluded points. Kept with `g2` at each state change, because
    /// without AVX-512's rounding control a vector conversion with directed rounding costs a
    /// dozen instructions per eight points, more than the distance itself. Only the AVX2 pass
    /// reads them, so on other CPUs they are empty and a state change writes g² alone (the Q
    /// entries carry (0, 0) there, see [`scale_bounds`]): on a Zen 4 EPYC the two extra
    /// stores per position cost about a tenth of a 200-point decision.
    glo32: Aligned<Wide>,
    ghi32: Aligned<Wide>,
    /// The pre-filter's f32 copy in wide blocks: coordinates (block → dimension → lanes),
    /// feature codes and Σ_j w_j x_j² of each lane (0 on padding). The AVX-512 pass rounds
    /// the scale factors from `g2` as it goes; the AVX2 pass reads `glo32` and `ghi32`.
    x32: Aligned<Wide>,
    f16: Aligned<[u8; WIDE]>,
    nx32: Aligned<Wide>,
    /// The largest Σ_j w_j x_j² and, per dimension, the largest |x_j|: they bound the
    /// pre-filter's rounding error for a query (see [`Flat::prefilter_error`]).
    nx_max: f64,
    abs_max: Vec<f64>,
    /// Whether every coordinate, weight and Σ w x² is within the pre-filter's range.
    f32_ok: bool,
    /// The feature terms for 0..=7 mismatches, computed in f64 as `Schema::feature_term`
    /// does, then rounded to f32 (lanes 8..16 unused).
    feature_table: Wide,
    /// The same for the AVX2 pass, rotated by k: lane i holds the term of (i + k) mod 8
    /// mismatches. The equal-compares (−1 each) of e matching features sum to −e, whose low
    /// three bits, all the permutation reads, are (8 − e) mod 8: that lane holds the term of
    /// k − e mismatches, so the pass needs no addition of k per block (and no register for
    /// it).
    feature_table_rotated: [f32; LANES],
    /// Scratch of the pre-filter: the lower key bounds by position (the AVX2 pass keeps d̃²
    /// there first), and per label the lane minima of the upper and of the lower bounds (the
    /// AVX2 pass folds the lower ones to eight lanes, stored in both halves: only whether one
    /// is small enough is asked of them).
    lower: Aligned<Wide>,
    /// Scratch: candidate positions (one slot per position).
    cand: Vec<u32>,
    upper_lanes: Aligned<Wide>,
    lower_lanes: Aligned<Wide>,
}

/// The smallest key per lane and its position (`u32::MAX` when the lane had no finite key).
type LaneMin = (Block, [u32; LANES]);

/// The vector instructions the f32 pre-filter is written for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Isa {
    /// AVX-512F: sixteen lanes per register, rounding directed per instruction.
    Avx512,
    /// AVX2 and FMA: two registers per wide block, every operation rounded to nearest, with
    /// the slack of [`Flat::bounds_pass_avx2`] instead of directed rounding.
    Avx2,
}

impl Isa {
    /// What this CPU runs, detected once per process.
    fn current() -> Option<Self> {
        static ISA: std::sync::OnceLock<Option<Isa>> = std::sync::OnceLock::new();
        *ISA.get_or_init(Isa::detect)
    }

    fn detect() -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx512f") && has!("popcnt") {
                return Some(Isa::Avx512);
            }
            if has!("avx2") && has!("fma") && has!("popcnt") {
                return Some(Isa::Avx2);
            }
        }
        None
    }
}

impl Flat {
    pub fn build(db: &Database) -> Self {
        Self::build_for(db, Isa::current())
    }

    /// [`Flat::build`] for the pass of `isa` (the tests run each pass the CPU supports).
    fn build_for(db: &Database, isa: Option<Isa>) -> Self {
        let sdim = db.schema().dim();
        let dim = sdim.max(1);
        let k = db.schema().feature_count();
        let kstride = k.max(1);
        let n = db.len();
        let mut order: Vec<u32> = (0..n as u32).collect();
        order.sort_by_key(|&id| (db.label(PointId(id)), id));
        let mut perm = Vec::with_capacity(n + LANES * 8);
        let mut ranges = [(0u32, 0u32); MAX_LABELS];
        let mut i = 0;
        while i < n {
            let label = db.label(PointId(order[i]));
            let start = perm.len();
            while i < n && db.label(PointId(order[i])) == label {
                perm.push(order[i]);
                i += 1;
            }
            ranges[label as usize] = (start as u32, perm.len() as u32);
            while perm.len() % WIDE != 0 {
                perm.push(u32::MAX);
            }
        }
        if perm.is_empty() {
            perm.resize(WIDE, u32::MAX);
        }
        let blocks = perm.len() / LANES;
        let mut pos = vec![0u32; n];
        let mut xs = Aligned::filled([0.0; LANES], blocks * dim);
        let mut fs = Aligned::filled([0u8; LANES], blocks * kstride);
        let mut g2 = Aligned::filled([f64::NAN; LANES], blocks);
        for (p, &id) in perm.iter().enumerate() {
            if id == u32::MAX {
                continue;
            }
            let (b, l) = (p / LANES, p % LANES);
            pos[id as usize] = p as u32;
            g2[b][l] = 1.0;
            for (j, &x) in db.continuous(PointId(id)).iter().enumerate() {
                xs[b * dim + j][l] = x;
            }
            for (j, &c) in db.features(PointId(id)).iter().enumerate() {
                fs[b * kstride + j][l] = c;
            }
        }
        let mut weights = db.schema().weights().to_vec();
        weights.resize(dim, 0.0);
        let wide = perm.len() / WIDE;
        let mut x32 = Aligned::filled([0.0f32; WIDE], wide * dim);
        let mut f16 = Aligned::filled([0u8; WIDE], wide * kstride);
        let mut nx32 = Aligned::filled([0.0f32; WIDE], wide);
        let mut abs_max = vec![0.0f64; dim];
        let mut nx_max = 0.0f64;
        for p in 0..perm.len() {
            let (b, l) = (p / LANES, p % LANES);
            let (wb, wl) = (p / WIDE, p % WIDE);
            let mut nx = 0.0;
            for (j, (&w, a)) in weights.iter().zip(abs_max.iter_mut()).enumerate() {
                let x = xs[b * dim + j][l];
                nx += w * (x * x);
                *a = a.max(x.abs());
                x32[wb * dim + j][wl] = x as f32;
            }
            for j in 0..k {
                f16[wb * kstride + j][wl] = fs[b * kstride + j][l];
            }
            nx32[wb][wl] = nx as f32;
            nx_max = nx_max.max(nx);
        }
        let (glo32, ghi32) = if isa == Some(Isa::Avx2) {
            (wide_scales(&g2, g2_lower), wide_scales(&g2, f32_up))
        } else {
            (
                Aligned::filled([0.0; WIDE], 0),
                Aligned::filled([0.0; WIDE], 0),
            )
        };
        let feature_weight = db.schema().feature_weight();
        let feature_table: Wide = std::array::from_fn(|m| {
            let f = m as f64 / k as f64;
            (feature_weight * f * f) as f32
        });
        let f32_ok = nx_max <= PREFILTER_RANGE
            && feature_weight <= PREFILTER_RANGE
            && abs_max.iter().all(|&a| a <= PREFILTER_RANGE)
            && weights.iter().all(|&w| w <= PREFILTER_RANGE);

        Self {
            dim,
            k,
            kstride,
            xs,
            fs,
            perm,
            pos,
            ranges,
            weights,
            feature_weight,
            g2,
            state: None,
            generation: 0,
            touched: Vec::new(),
            qv: vec![0.0; dim],
            qfv: vec![0; kstride],
            d2: Aligned::filled([0.0; LANES], blocks),
            keys: Aligned::filled([0.0; LANES], blocks),
            saved: Vec::new(),
            isa,
            round_bounds: isa == Some(Isa::Avx2) && Isa::current() != Some(Isa::Avx2),
            glo32,
            ghi32,
            x32,
            f16,
            nx32,
            nx_max,
            abs_max,
            f32_ok,
            feature_table,
            feature_table_rotated: std::array::from_fn(|i| feature_table[(i + k) % LANES]),
            lower: Aligned::filled([0.0; WIDE], wide),
            cand: vec![0; wide * WIDE],
            upper_lanes: Aligned::filled([f32::INFINITY; WIDE], MAX_LABELS),
            lower_lanes: Aligned::filled([f32::NAN; WIDE], MAX_LABELS),
        }
    }

    /// Whether a query with or without a point mask is answered faster here than by the
    /// trees (see [`flat_limit`] and [`EXACT_FLAT_LIMIT`]).
    pub fn suits(&self, point_mask: bool) -> bool {
        let points = self.pos.len();
        if points <= EXACT_FLAT_LIMIT {
            return true;
        }
        !point_mask && self.f32_ok && self.dim <= 8 && self.k <= 7 && self.isa.is_some()
    }

    /// Forgets the laid-out scale factors: the next [`Flat::refresh`] lays them out again.
    pub fn invalidate(&mut self) {
        self.state = None;
    }

    /// Lays out the scale factors of `state` by position (only when the state or Q changed).
    pub fn refresh(&mut self, q: &QTable, state: StateKey) {
        if self.state == Some(state) && self.generation == q.generation() {
            return;
        }
        match (self.isa, self.round_bounds) {
            (Some(Isa::Avx2), false) => self.refresh_with::<true, false>(q, state),
            (Some(Isa::Avx2), true) => self.refresh_with::<true, true>(q, state),
            _ => self.refresh_with::<false, false>(q, state),
        }
    }

    /// [`Flat::refresh`], writing the AVX2 pass's f32 bounds of g² too when `BOUNDS` (rounded
    /// from g² when `ROUND`, else as the Q entries carry them).
    #[inline(always)]
    fn refresh_with<const BOUNDS: bool, const ROUND: bool>(&mut self, q: &QTable, state: StateKey) {
        // Local borrows, so the loops keep the slices in registers. One pass resets the
        // previous state's positions and one writes the new ones while recording them, each
        // writing g² and its f32 bounds together (the three arrays have one slot per
        // position, so one check covers all three; a point outside the database gets an
        // out-of-range position, which the check skips). `touched` is sized once and
        // written through: pushing one by one made the loop reload the vector's length and
        // capacity after every store.
        let g2 = self.g2.as_flattened_mut();
        let n = if BOUNDS { g2.len() } else { 0 };
        let lo = &mut self.glo32.as_flattened_mut()[..n];
        let hi = &mut self.ghi32.as_flattened_mut()[..n];
        for &p in &self.touched {
            let p = p as usize;
            if p < g2.len() {
                g2[p] = 1.0;
                if BOUNDS {
                    (lo[p], hi[p]) = (G_LO_ONE, 1.0);
                }
            }
        }
        let row = q.row(state);
        let pos = &self.pos[..];
        self.touched.resize(row.len(), u32::MAX);
        for (t, e) in self.touched.iter_mut().zip(row) {
            *t = pos.get(e.point.index()).copied().unwrap_or(u32::MAX);
            let p = *t as usize;
            if p < g2.len() {
                g2[p] = e.scale2;
                if BOUNDS {
                    (lo[p], hi[p]) = if ROUND {
                        (g2_lower(e.scale2), f32_up(e.scale2))
                    } else {
                        e.scale2_f32
                    };
                }
            }
        }
        self.state = Some(state);
        self.generation = q.generation();
    }

    /// Phase 1 and phase 2 over the labels in `labels`; returns the chosen label with its N
    /// best entries in `tops`, or `None` when no point is applicable.
    pub fn search(
        &mut self,
        labels: LabelSet,
        q: &[f64],
        qf: &[u8],
        excluded: &[PointId],
        point_mask: Option<&[bool]>,
        tops: &mut Tops,
    ) -> Option<u8> {
        self.qv[..q.len()].copy_from_slice(q);
        self.qfv[..qf.len()].copy_from_slice(qf);
        // Exclusions: a NaN g² for the decision makes their keys NaN, which never win.
        self.saved.clear();
        // The f32 bounds exist only where the AVX2 pass runs (empty elsewhere).
        for p in excluded {
            let pos = self.pos[p.index()] as usize;
            let g = &mut self.g2[pos / LANES][pos % LANES];
            let (l, h) = match (
                self.glo32.get_mut(pos / WIDE),
                self.ghi32.get_mut(pos / WIDE),
            ) {
                (Some(lb), Some(hb)) => (
                    std::mem::replace(&mut lb[pos % WIDE], f32::NAN),
                    std::mem::replace(&mut hb[pos % WIDE], f32::NAN),
                ),
                _ => (f32::NAN, f32::NAN),
            };
            self.saved
                .push((pos as u32, std::mem::replace(g, f64::NAN), l, h));
        }
        let found = self.search_dispatch(labels, point_mask, tops);
        // Restore in reverse, so a point excluded twice gets its true g² back.
        for &(pos, g, l, h) in self.saved.iter().rev() {
            let pos = pos as usize;
            self.g2[pos / LANES][pos % LANES] = g;
            if let (Some(lb), Some(hb)) = (
                self.glo32.get_mut(pos / WIDE),
                self.ghi32.get_mut(pos / WIDE),
            ) {
                (lb[pos % WIDE], hb[pos % WIDE]) = (l, h);
            }
        }
        found
    }

    fn search_dispatch(
        &mut self,
        labels: LabelSet,
        point_mask: Option<&[bool]>,
        tops: &mut Tops,
    ) -> Option<u8> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports AVX-512F, checked just above.
                return unsafe { self.search_avx512(labels, point_mask, tops) };
            }
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                return unsafe { self.search_avx2(labels, point_mask, tops) };
            }
        }
        self.search_shapes(labels, point_mask, tops)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn search_avx512(
        &mut self,
        labels: LabelSet,
        point_mask: Option<&[bool]>,
        tops: &mut Tops,
    ) -> Option<u8> {
        self.search_shapes(labels, point_mask, tops)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn search_avx2(
        &mut self,
        labels: LabelSet,
        point_mask: Option<&[bool]>,
        tops: &mut Tops,
    ) -> Option<u8> {
        self.search_shapes(labels, point_mask, tops)
    }

    /// The paper's two shapes (GG: 6 dimensions; LL/LG: 4 dimensions and 4 features) get
    /// their own fully unrolled copies of the block loop.
    #[inline(always)]
    fn search_shapes(
        &mut self,
        labels: LabelSet,
        point_mask: Option<&[bool]>,
        tops: &mut Tops,
    ) -> Option<u8> {
        match (self.dim, self.k) {
            (6, 0) => self.search_generic(6, 0, labels, point_mask, tops),
            (4, 4) => self.search_generic(4, 4, labels, point_mask, tops),
            (d, k) => self.search_generic(d, k, labels, point_mask, tops),
        }
    }

    #[inline(always)]
    fn search_generic(
        &mut self,
        dim: usize,
        k: usize,
        labels: LabelSet,
        point_mask: Option<&[bool]>,
        tops: &mut Tops,
    ) -> Option<u8> {
        #[cfg(target_arch = "x86_64")]
        if point_mask.is_none() && dim <= 8 && k <= 7 {
            // SAFETY: `isa` names what the CPU was found to support, and the shape fits the
            // registers of the bounds passes.
            let found = unsafe {
                match (self.isa, dim, k) {
                    (Some(Isa::Avx512), 6, 0) => {
                        self.search_prefiltered_avx512::<6, 0>(6, 0, labels, tops)
                    }
                    (Some(Isa::Avx512), 4, 4) => {
                        self.search_prefiltered_avx512::<4, 4>(4, 4, labels, tops)
                    }
                    (Some(Isa::Avx512), d, k) => {
                        self.search_prefiltered_avx512::<0, 0>(d, k, labels, tops)
                    }
                    (Some(Isa::Avx2), 6, 0) => {
                        self.search_prefiltered_avx2::<6, 0>(6, 0, labels, tops)
                    }
                    (Some(Isa::Avx2), 4, 4) => {
                        self.search_prefiltered_avx2::<4, 4>(4, 4, labels, tops)
                    }
                    (Some(Isa::Avx2), d, k) => {
                        self.search_prefiltered_avx2::<0, 0>(d, k, labels, tops)
                    }
                    (None, ..) => None,
                }
            };
            // `None`: magnitudes too large for the pre-filter; the exact pass follows.
            if let Some(found) = found {
                return found;
            }
        }
        let mut best: Option<(f64, u32, u8)> = None;
        let mut chosen_lanes: LaneMin = ([f64::INFINITY; LANES], [u32::MAX; LANES]);
        for label in labels.iter() {
            let (s, e) = self.ranges[label as usize];
            if s == e {
                continue;
            }
            let (bs, be) = (s as usize / LANES, (e as usize).div_ceil(LANES));
            let mut lanes = self.keys_pass_best(dim, k, bs, be);
            if let Some(mask) = point_mask {
                for p in s as usize..e as usize {
                    if !mask[self.perm[p] as usize] {
                        self.keys[p / LANES][p % LANES] = f64::NAN;
                    }
                }
                lanes = lane_min(&self.keys[bs..be], bs);
            }
            // A label whose smallest lane key is already beaten cannot hold the nearest
            // point: skip the position reduction (equal keys still go on, for the id order).
            if best.is_some_and(|(bk, _, _)| lane_min_key(&lanes) > bk) {
                continue;
            }
            let Some((key, p)) = self.reduce(&lanes, s as usize, e as usize) else {
                continue;
            };
            let id = self.perm[p];
            if best.is_none_or(|(bk, bid, _)| key < bk || (key == bk && id < bid)) {
                best = Some((key, id, label));
                chosen_lanes = lanes;
            }
        }
        let (_, best_id, label) = best?;
        self.phase2(label, &chosen_lanes, tops);
        debug_assert_eq!(
            tops.list(label as usize).first().map(|f| f.id),
            Some(best_id)
        );
        Some(label)
    }

    /// A bound E on |d̃² − d²| for every point and the current query, where d̃² is the
    /// pre-filter's expanded form Σ w x² − 2 Σ (w q) x + Σ w q² computed in f32 and d² the
    /// exact one (computed in f64 as [`crate::Schema::squared_distance`] does); `None` when
    /// the magnitudes leave the range this bound covers, and the exact pass is used instead.
    ///
    /// The terms of the expanded form add up in absolute value to at most
    /// S = max Σ w x² + Σ w q² + 2 Σ w max|x| |q| + w_f (weights are ≥ 0). Rounding the
    /// coordinates, Σ w x², −2 w q, Σ w q² and the feature terms to f32 and the dim + 3
    /// rounded f32 operations each add at most 2⁻²⁴ of S, or 2⁻¹⁵⁰ (times max|x| for −2 w q)
    /// where a value falls below f32's normal range; the f64 distance is within 2⁻⁵⁰ S of the
    /// real one. E = 2⁻²⁴ (2 dim + 16) S + 2⁻¹⁴⁹ (Σ (max|x_j| + |2 w_j q_j|) + 2 dim + 16)
    /// covers all of it about twice over. Coordinates, weights and S up to 2¹⁰⁰ keep every
    /// partial sum far from f32's overflow.
    ///
    /// Returns Σ w q² with E. Each dimension's terms are independent, so they are summed
    /// pairwise: a decision waits on this before its pass can finish, and a running sum
    /// over the dimensions is a chain of dependent additions.
    #[inline(always)]
    fn prefilter_error(&self, dim: usize) -> Option<(f64, f64)> {
        if !self.f32_ok || dim > 8 {
            return None;
        }
        let (mut wq2, mut spread, mut tiny) = ([0.0; 8], [0.0; 8], [0.0; 8]);
        for j in 0..dim {
            let (w, q) = (self.weights[j], self.qv[j]);
            if q.abs() > PREFILTER_RANGE {
                return None;
            }
            let c = 2.0 * w * q.abs();
            wq2[j] = w * (q * q);
            spread[j] = c * self.abs_max[j];
            tiny[j] = self.abs_max[j] + c;
        }
        let cq = pairwise8(&wq2);
        let s = (self.nx_max + self.feature_weight) + (cq + pairwise8(&spread));
        if s.is_nan() || s > PREFILTER_RANGE {
            return None;
        }
        const U32: f64 = 5.960464477539063e-8; // 2^-24
        const SUB: f64 = 1.401298464324817e-45; // 2^-149
        let tiny = (2 * dim + 16) as f64 + pairwise8(&tiny);
        Some((cq, (U32 * (2 * dim + 16) as f64 * s + SUB * tiny) * 1.0001))
    }

    /// The exact d², g² and key of the point at position `p`, with the operations of
    /// [`Flat::keys_pass`] in its order (so bit-identical to it and to the reference).
    #[inline(always)]
    fn exact_entry(&self, dim: usize, k: usize, p: usize) -> Entry {
        let (b, l) = (p / LANES, p % LANES);
        let mut acc = 0.0;
        for j in 0..dim {
            let t = self.xs[b * dim + j][l] - self.qv[j];
            acc += self.weights[j] * (t * t);
        }
        if k > 0 {
            let mut mis = 0u32;
            for j in 0..k {
                mis += (self.fs[b * self.kstride + j][l] != self.qfv[j]) as u32;
            }
            let f = mis as f64 / k as f64;
            acc += self.feature_weight * f * f;
        }
        let g2 = self.g2[b][l];
        Entry {
            key: acc * g2,
            d2: acc,
            g2,
            id: self.perm[p],
        }
    }

    /// Phase 1 and phase 2 with the expanded pre-filter: one pass per label computes d̃² in
    /// f32, sixteen points per vector and one FMA per dimension (against four f64 operations
    /// per eight points for the exact form), stores a lower bound of each key and keeps the
    /// lane minima of the upper bounds; then only the points whose lower bound does not
    /// exceed the smallest upper bound (phase 1), or the N-th smallest lane minimum of the
    /// chosen label's upper bounds (phase 2), get their exact f64 key.
    ///
    /// The bounds are exact, not approximate. With E from [`Flat::prefilter_error`],
    /// d̃² − E ≤ d² ≤ d̃² + E; g² is rounded down to f32 (G⁻) in the pass, and
    /// G⁺ = max(G⁻, f32's least normal number) · (1 + 2⁻²³) is at least the next f32 above
    /// G⁻ (G⁺ = +∞ where G⁻ = f32::MAX, which any g² above f32's range rounds down to), so
    /// G⁻ ≤ g² ≤ G⁺. The bounds L = (d̃² − E) · G⁻ and U = (d̃² + E) · G⁺ are
    /// computed with the rounding directed down and up (AVX-512's per-instruction rounding),
    /// so L ≤ d² · g² ≤ U as real numbers. Rounding is monotone and L, U are f64 numbers too,
    /// so L ≤ key = fl(d² · g²) ≤ U, also when a key underflows or overflows. Hence the
    /// nearest point has L ≤ k ≤ min U, and the N nearest of a label have L ≤ k ≤ its N-th
    /// smallest lane minimum of U (those minima belong to N distinct points). Excluded points and padding carry a
    /// NaN G, so both their bounds are NaN and never pass a comparison.
    ///
    /// `D` and `K` fix the shape at compile time (0: take `dim` and `k`), so the paper's two
    /// shapes get fully unrolled loops.
    ///
    /// `W512` picks the AVX-512 helpers, else the AVX2 ones; the callers
    /// ([`Flat::search_prefiltered_avx512`], [`Flat::search_prefiltered_avx2`]) enable the
    /// instructions, and this body is inlined into them.
    ///
    /// # Safety
    /// The CPU must support what `W512` names: AVX-512F and POPCNT, or AVX2, FMA and POPCNT.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn search_prefiltered<const D: usize, const K: usize, const W512: bool>(
        &mut self,
        dim: usize,
        k: usize,
        labels: LabelSet,
        tops: &mut Tops,
    ) -> Option<Option<u8>> {
        let (dim, k) = if D > 0 { (D, K) } else { (dim, k) };
        let (cq, err) = self.prefilter_error(dim)?;
        // SAFETY (every helper call below): the caller guarantees the CPU has what `W512`
        // names.
        let t1 = unsafe {
            if W512 {
                self.bounds_pass_avx512::<D, K>(dim, k, cq, err, labels)
            } else {
                self.bounds_pass_avx2::<D, K>(dim, k, cq, err, labels)
            }
        };
        let Some(t1) = t1 else {
            return Some(None);
        };
        let le_mask16 = |v: &Wide, t: f32| unsafe {
            if W512 {
                le_mask16_avx512(v, t)
            } else {
                le_mask16_avx2(v, t)
            }
        };
        // A label whose smallest lower bound exceeds the threshold holds no candidate (NaN,
        // for a label without points, fails too). The nearest point is a candidate, so when
        // a single label holds candidates it is the chosen one, and phase 2 finds the nearest
        // point first in its list without a phase-1 pass over the candidates.
        let has_candidates = |f: &Self, l: u8| le_mask16(&f.lower_lanes[l as usize], t1) != 0;
        let mut with_candidates = labels.iter().filter(|&l| has_candidates(self, l));
        let Some(first) = with_candidates.next() else {
            return Some(None);
        };
        let single = with_candidates.next().is_none();
        let mut best: Option<(f64, u32, u8)> = None;
        for label in labels.iter() {
            if single || !has_candidates(self, label) {
                continue;
            }
            let (bs, be) = self.wide_blocks(label);
            // SAFETY: as above.
            let found = unsafe {
                if W512 {
                    self.collect_avx512(bs, be, t1)
                } else {
                    self.collect_avx2(bs, be, t1)
                }
            };
            for i in 0..found {
                let en = self.exact_entry(dim, k, self.cand[i] as usize);
                if best.is_none_or(|(bk, bid, _)| en.key < bk || (en.key == bk && en.id < bid)) {
                    best = Some((en.key, en.id, label));
                }
            }
        }
        let (best_id, label) = match best {
            _ if single => (None, first),
            Some((_, id, label)) => (Some(id), label),
            None => return Some(None),
        };
        let lab = label as usize;
        let bound = if tops.n > WIDE {
            f32::INFINITY
        } else {
            let v = &self.upper_lanes[lab];
            // SAFETY: as above.
            if W512 {
                unsafe { nth_smallest16_avx512(v, tops.n) }
            } else {
                unsafe { nth_smallest16_avx2(v, tops.n) }
            }
        };
        let (bs, be) = self.wide_blocks(label);
        // SAFETY: as above.
        let found = unsafe {
            if W512 {
                self.collect_avx512(bs, be, bound)
            } else {
                self.collect_avx2(bs, be, bound)
            }
        };
        let mut t = bound;
        // Candidates come in ascending position, so ties on the key are offered lowest id
        // first.
        for i in 0..found {
            let p = self.cand[i] as usize;
            if self.lower[p / WIDE][p % WIDE] > t {
                continue;
            }
            let en = self.exact_entry(dim, k, p);
            if !tops.admits(lab, en.key, en.id) {
                continue;
            }
            tops.insert(lab, en);
            t = f32_up(tops.threshold(lab)).min(bound);
        }
        debug_assert!(best_id.is_none() || tops.list(lab).first().map(|f| f.id) == best_id);
        // A single label with candidates has its nearest point among them.
        Some((!tops.list(lab).is_empty()).then_some(label))
    }

    /// [`Flat::search_prefiltered`] in AVX-512.
    ///
    /// # Safety
    /// The CPU must support AVX-512F and POPCNT.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,popcnt")]
    unsafe fn search_prefiltered_avx512<const D: usize, const K: usize>(
        &mut self,
        dim: usize,
        k: usize,
        labels: LabelSet,
        tops: &mut Tops,
    ) -> Option<Option<u8>> {
        // SAFETY: the caller guarantees AVX-512F and POPCNT.
        unsafe { self.search_prefiltered::<D, K, true>(dim, k, labels, tops) }
    }

    /// [`Flat::search_prefiltered`] in AVX2.
    ///
    /// # Safety
    /// The CPU must support AVX2, FMA and POPCNT.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,popcnt")]
    unsafe fn search_prefiltered_avx2<const D: usize, const K: usize>(
        &mut self,
        dim: usize,
        k: usize,
        labels: LabelSet,
        tops: &mut Tops,
    ) -> Option<Option<u8>> {
        // SAFETY: the caller guarantees AVX2, FMA and POPCNT.
        unsafe { self.search_prefiltered::<D, K, false>(dim, k, labels, tops) }
    }

    /// The positions in wide blocks `bs..be` whose lower bound is at most `t`, ascending,
    /// into `cand`; returns how many. Each block's lanes are compressed in a register and
    /// stored whole, with no branch per block on whether it holds a candidate: the next
    /// block's store overwrites the lanes past the candidates. (A compressing store to memory
    /// is microcoded on AMD's Zen 4, dozens of cycles each; it took a fifth of a 200-point
    /// decision there.)
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,popcnt")]
    fn collect_avx512(&mut self, bs: usize, be: usize, t: f32) -> usize {
        use std::arch::x86_64::*;
        let tv = _mm512_set1_ps(t);
        let lanes = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
        let out = self.cand.as_mut_ptr();
        let mut n = 0usize;
        for b in bs..be {
            // SAFETY: block b < be is in `lower`; `cand` holds one slot per position, and
            // n ≤ 16 · (b − bs) before block b, so the sixteen slots from n stay within the
            // positions of blocks bs..=b.
            unsafe {
                let m =
                    _mm512_cmp_ps_mask::<_CMP_LE_OQ>(_mm512_loadu_ps(self.lower[b].as_ptr()), tv);
                let at = _mm512_add_epi32(_mm512_set1_epi32((b * WIDE) as i32), lanes);
                _mm512_storeu_si512(out.add(n) as *mut _, _mm512_maskz_compress_epi32(m, at));
                n += m.count_ones() as usize;
            }
        }
        n
    }

    /// [`Flat::collect_avx512`] in AVX2: a block's two halves give one sixteen-bit mask, whose
    /// set bits are appended in ascending order.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,popcnt")]
    fn collect_avx2(&mut self, bs: usize, be: usize, t: f32) -> usize {
        let mut n = 0usize;
        for b in bs..be {
            let mut m = le_mask16_avx2(&self.lower[b], t);
            while m != 0 {
                // `cand` holds one slot per position, and at most one is written per position.
                if let Some(c) = self.cand.get_mut(n) {
                    *c = (b * WIDE) as u32 + m.trailing_zeros();
                }
                n += 1;
                m &= m - 1;
            }
        }
        n
    }

    /// The 16-point blocks of `label`'s run.
    #[inline(always)]
    fn wide_blocks(&self, label: u8) -> (usize, usize) {
        let (s, e) = self.ranges[label as usize];
        (s as usize / WIDE, (e as usize).div_ceil(WIDE))
    }

    /// The pre-filter's pass over the runs of `labels`: stores the lower key bounds
    /// L = (d̃² − E) · G⁻ into `lower`, and per label the lane minima of the upper bounds
    /// U = (d̃² + E) · G⁺ (+∞ for a lane without a point) into `upper_lanes` and the lane
    /// minima of L into `lower_lanes`. Returns the smallest U over all the labels, `None` when
    /// they hold no point.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,popcnt")]
    unsafe fn bounds_pass_avx512<const D: usize, const K: usize>(
        &mut self,
        dim: usize,
        k: usize,
        cq: f64,
        err: f64,
        labels: LabelSet,
    ) -> Option<f32> {
        use std::arch::x86_64::*;
        const DOWN: i32 = _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC;
        const UP: i32 = _MM_FROUND_TO_POS_INF | _MM_FROUND_NO_EXC;
        let (dim, k) = if D > 0 { (D, K) } else { (dim, k) };
        let kstride = self.kstride;
        let mut cb = [_mm512_setzero_ps(); 8];
        for ((c, &w), &q) in cb.iter_mut().zip(&self.weights[..dim]).zip(&self.qv[..dim]) {
            *c = _mm512_set1_ps((-2.0 * (w * q)) as f32);
        }
        let mut qfb = [_mm512_setzero_si512(); 8];
        for (b, &c) in qfb.iter_mut().zip(&self.qfv[..k]) {
            *b = _mm512_set1_epi32(c as i32);
        }
        // SAFETY: the array holds sixteen lanes.
        let table = unsafe { _mm512_loadu_ps(self.feature_table.as_ptr()) };
        let one = _mm512_set1_epi32(1);
        // Σ w q² ∓ E, rounded outwards, are added last with the rounding directed, so
        // d̃² − E ≥ fl↓(a + c⁻) and fl↑(a · (1 + 2⁻²³) + c⁺) ≥ (d̃² + E) · (1 + 2⁻²³)
        // (d̃² + E ≥ d² ≥ 0), where a = Σ w x² − 2 Σ (w q) x: the upper side carries the
        // factor by which G⁻ may fall short of g² (see below), so it costs no multiply.
        let c_lo = _mm512_set1_ps(_mm_cvtss_f32(_mm_cvt_roundsd_ss::<DOWN>(
            _mm_setzero_ps(),
            _mm_set_sd(cq - err),
        )));
        let c_hi = _mm512_set1_ps(f32_up((cq + err) * (1.0 + f32::EPSILON as f64)));
        let mut t1 = _mm512_set1_ps(f32::INFINITY);
        let mut any = false;
        let xs = self.x32.as_ptr() as *const f32;
        let fs = self.f16.as_ptr() as *const u8;
        let nx = self.nx32.as_ptr() as *const f32;
        let g2 = self.g2.as_ptr() as *const f64;
        // g² ≤ the successor of G⁻ ≤ max(G⁻, least normal f32) · (1 + 2⁻²³) for every
        // 0 ≤ G⁻ < f32::MAX: a normal G⁻ is at most 2⁻²³ · G⁻ below its successor, and below
        // f32's normal range the successor is at most its least normal number. (Not G⁻ + 2⁻¹⁴⁹: a
        // subnormal operand costs a microcode assist per vector on Intel cores.)
        let up_factor = _mm512_set1_ps(1.0 + f32::EPSILON);
        let least_normal = _mm512_set1_ps(f32::MIN_POSITIVE);
        let largest = _mm512_set1_ps(f32::MAX);
        let inf = _mm512_set1_ps(f32::INFINITY);
        let lower = self.lower.as_mut_ptr() as *mut f32;
        for label in labels.iter() {
            let (s, e) = self.ranges[label as usize];
            if s == e {
                self.lower_lanes[label as usize] = [f32::NAN; WIDE];
                continue;
            }
            any = true;
            let (bs, be) = (s as usize / WIDE, (e as usize).div_ceil(WIDE));
            let mut hi_min = _mm512_set1_ps(f32::INFINITY);
            let mut lo_min = hi_min;
            // SAFETY (all loads and stores below): block b of `nx32` and `lower` is in bounds
            // for b < be ≤ wide blocks, and so are f64 blocks 2b and 2b + 1 of `g2`; blocks
            // b · dim + j (j < dim) of `x32` and b · kstride + j (j < k ≤ kstride) of `f16`
            // exist because each wide block has that many.
            unsafe {
                for b in bs..be {
                    let xb = xs.add(b * dim * WIDE);
                    // One chain of FMAs: the blocks are independent, so the core overlaps
                    // their chains, and a second accumulator would cost an addition per block
                    // on the one port that executes 512-bit arithmetic here.
                    let mut acc = _mm512_loadu_ps(nx.add(b * WIDE));
                    for (j, c) in cb[..dim].iter().enumerate() {
                        acc = _mm512_fmadd_ps(_mm512_loadu_ps(xb.add(j * WIDE)), *c, acc);
                    }
                    if k > 0 {
                        let fb = fs.add(b * kstride * WIDE);
                        let mut mis = _mm512_setzero_si512();
                        for (j, &c) in qfb[..k].iter().enumerate() {
                            let f = _mm512_cvtepu8_epi32(_mm_loadu_si128(
                                fb.add(j * WIDE) as *const __m128i
                            ));
                            let ne = _mm512_cmpneq_epi32_mask(f, c);
                            mis = _mm512_mask_add_epi32(mis, ne, mis, one);
                        }
                        acc = _mm512_add_ps(acc, _mm512_permutexvar_ps(mis, table));
                    }
                    // G⁻: the sixteen g² rounded down to f32 (NaN stays NaN; above f32's range
                    // f32::MAX).
                    let g0 = _mm512_cvt_roundpd_ps::<DOWN>(_mm512_loadu_pd(g2.add(b * WIDE)));
                    let g1 = _mm512_cvt_roundpd_ps::<DOWN>(_mm512_loadu_pd(g2.add(b * WIDE + 8)));
                    let glo = _mm512_castpd_ps(_mm512_insertf64x4::<1>(
                        _mm512_castpd256_pd512(_mm256_castps_pd(g0)),
                        _mm256_castps_pd(g1),
                    ));
                    // `max` returns its second operand when either is NaN: NaN stays NaN. A
                    // G⁻ of f32::MAX stands for any g² above f32's range: G⁺ = +∞.
                    let saturated = _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(glo, largest);
                    let gmax = _mm512_mask_mov_ps(_mm512_max_ps(least_normal, glo), saturated, inf);
                    let lo =
                        _mm512_mul_round_ps::<DOWN>(_mm512_add_round_ps::<DOWN>(acc, c_lo), glo);
                    let hi = _mm512_mul_round_ps::<UP>(
                        _mm512_fmadd_round_ps::<UP>(acc, up_factor, c_hi),
                        gmax,
                    );
                    _mm512_storeu_ps(lower.add(b * WIDE), lo);
                    // `min` returns its second operand when either is NaN: NaN bounds are
                    // skipped.
                    hi_min = _mm512_min_ps(hi, hi_min);
                    lo_min = _mm512_min_ps(lo, lo_min);
                }
                _mm512_storeu_ps(self.upper_lanes[label as usize].as_mut_ptr(), hi_min);
                _mm512_storeu_ps(self.lower_lanes[label as usize].as_mut_ptr(), lo_min);
            }
            t1 = _mm512_min_ps(hi_min, t1);
        }
        // One horizontal reduction for all labels.
        any.then(|| _mm512_reduce_min_ps(t1))
    }

    /// [`Flat::bounds_pass_avx512`] for a CPU with AVX2 and FMA but not AVX-512: the same
    /// d̃² (each wide block as two eight-lane halves), and bounds that hold although every
    /// operation rounds to nearest. With u = 2⁻²⁴, z = d̃² + E and the real products below
    /// (each ≥ 0 unless noted):
    ///
    /// - Lower: L = min(f32::MAX, fl(fl(a + c⁻) · G⁻ − 2⁻¹⁴⁷)) with c⁻ = fl↓(Σ w q² − E) and
    ///   G⁻ ≤ g² (1 − 2⁻²¹) from `glo32`. An addition that falls below f32's normal range is
    ///   exact, so fl(a + c⁻) ≤ (a + c⁻)(1 + u) when positive, and the FMA adds one more
    ///   factor 1 + u or, below the normal range, at most 2⁻¹⁵⁰, which the 2⁻¹⁴⁷ pays for:
    ///   L ≤ (a + c⁻) g² (1 + u)² (1 − 2⁻²¹) < (d̃² − E) g² ≤ d² g². A negative a + c⁻ gives
    ///   L ≤ 0. An overflow to +∞ means the real product is above f32::MAX, so the clamp stays
    ///   below the key.
    /// - Upper: U = fl(fl(a (1 + 2⁻²¹) + c⁺) · G⁺ + 2⁻¹⁴⁹) with
    ///   c⁺ = fl↑((Σ w q² + E)(1 + 2⁻²¹) + 2⁻¹⁴⁰) and G⁺ = fl↑(g²) ≥ g² from `ghi32`. The inner
    ///   FMA's exact value is at least z (1 + 2⁻²¹) + 2⁻¹⁴⁰, so its rounding keeps at least
    ///   z (1 + 2⁻²¹)(1 − u); the outer one keeps (1 − u) of a normal result or loses at most
    ///   2⁻¹⁵⁰ of the 2⁻¹⁴⁹ it adds: U ≥ d² g² (1 + 2⁻²¹)(1 − u)² > d² g² (1 + 2⁻²²), above
    ///   the key fl(d² · g²) in f64. An overflow gives +∞, a valid bound.
    ///
    /// NaN in `glo32`/`ghi32` (padding, excluded points) makes both bounds NaN, which no
    /// comparison passes and `min` skips.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn bounds_pass_avx2<const D: usize, const K: usize>(
        &mut self,
        dim: usize,
        k: usize,
        cq: f64,
        err: f64,
        labels: LabelSet,
    ) -> Option<f32> {
        use std::arch::x86_64::*;
        let (dim, k) = if D > 0 { (D, K) } else { (dim, k) };
        let kstride = self.kstride;
        const SLACK: f64 = 1.0 + 1.0 / 2_097_152.0; // 1 + 2⁻²¹, an f32
        let mut cb = [_mm256_setzero_ps(); 8];
        for ((c, &w), &q) in cb.iter_mut().zip(&self.weights[..dim]).zip(&self.qv[..dim]) {
            *c = _mm256_set1_ps((-2.0 * (w * q)) as f32);
        }
        let mut qfb = [_mm256_setzero_si256(); 8];
        for (b, &c) in qfb.iter_mut().zip(&self.qfv[..k]) {
            *b = _mm256_set1_epi32(c as i32);
        }
        // SAFETY: the table holds eight lanes.
        let table = unsafe { _mm256_loadu_ps(self.feature_table_rotated.as_ptr()) };
        let c_lo = _mm256_set1_ps(f32_down(cq - err));
        let c_hi = _mm256_set1_ps(f32_up((cq + err) * SLACK + 2f64.powi(-140)));
        let slack = _mm256_set1_ps(SLACK as f32);
        let lo_tiny = _mm256_set1_ps(-(2f32.powi(-147)));
        let hi_tiny = _mm256_set1_ps(f32::from_bits(1));
        let largest = _mm256_set1_ps(f32::MAX);
        let mut t1 = _mm256_set1_ps(f32::INFINITY);
        let mut any = false;
        let xs = self.x32.as_ptr() as *const f32;
        let fs = self.f16.as_ptr() as *const u8;
        let nx = self.nx32.as_ptr() as *const f32;
        let glo = self.glo32.as_ptr() as *const f32;
        let ghi = self.ghi32.as_ptr() as *const f32;
        let lower = self.lower.as_mut_ptr() as *mut f32;
        for label in labels.iter() {
            let (s, e) = self.ranges[label as usize];
            if s == e {
                self.lower_lanes[label as usize] = [f32::NAN; WIDE];
                continue;
            }
            any = true;
            let (bs, be) = (s as usize / WIDE, (e as usize).div_ceil(WIDE));
            let inf = _mm256_set1_ps(f32::INFINITY);
            // Sixteen lane minima of U for phase 2's bound, but one vector of L's minima: only
            // whether some L is small enough is asked of them. Each register fewer keeps the
            // loop's constants out of the stack.
            let (mut hi_min, mut lo_min) = ([inf; 2], inf);
            // SAFETY (all loads and stores below): half h of wide block b of `nx32`, `lower`,
            // `glo32` and `ghi32` is in bounds for b < be ≤ wide blocks; blocks b · dim + j
            // (j < dim) of `x32` and b · kstride + j (j < k ≤ kstride) of `f16` exist because
            // each wide block has that many. The eight-lane loads and stores are aligned, as
            // `_mm256_load_ps` requires: the arrays are `Aligned` (64-byte boundaries), a wide
            // block is 64 bytes and a half 32. (Aligned, because the unaligned intrinsics copy
            // through `ptr::copy_nonoverlapping`, whose overlap check the dev profile keeps:
            // it made a decision twice as slow in the extension `maturin develop` builds.)
            unsafe {
                // Two loops, d̃² first into `lower`, then its bounds over it: in one, the
                // query's and the bounds' constants outnumber the sixteen vector registers,
                // and the compiler spilled and shuffled them in every block.
                for b in bs..be {
                    for h in 0..2 {
                        let at = b * WIDE + h * 8;
                        let xb = xs.add(b * dim * WIDE + h * 8);
                        let mut acc = _mm256_load_ps(nx.add(at));
                        for (j, c) in cb[..dim].iter().enumerate() {
                            acc = _mm256_fmadd_ps(_mm256_load_ps(xb.add(j * WIDE)), *c, acc);
                        }
                        if k > 0 {
                            let fb = fs.add(b * kstride * WIDE + h * 8);
                            // An equal compare is −1: the sum is minus the matching features,
                            // which indexes the rotated table (see `feature_table_rotated`).
                            let mut eq = _mm256_setzero_si256();
                            for (j, &c) in qfb[..k].iter().enumerate() {
                                let f = _mm256_cvtepu8_epi32(_mm_loadl_epi64(
                                    fb.add(j * WIDE) as *const __m128i
                                ));
                                eq = _mm256_add_epi32(eq, _mm256_cmpeq_epi32(f, c));
                            }
                            acc = _mm256_add_ps(acc, _mm256_permutevar8x32_ps(table, eq));
                        }
                        _mm256_store_ps(lower.add(at), acc);
                    }
                }
                for b in bs..be {
                    for (h, hi_min) in hi_min.iter_mut().enumerate() {
                        let at = b * WIDE + h * 8;
                        let acc = _mm256_load_ps(lower.add(at));
                        // `min` returns its second operand when either is NaN: NaN stays NaN.
                        let lo = _mm256_min_ps(
                            largest,
                            _mm256_fmadd_ps(
                                _mm256_add_ps(acc, c_lo),
                                _mm256_load_ps(glo.add(at)),
                                lo_tiny,
                            ),
                        );
                        let hi = _mm256_fmadd_ps(
                            _mm256_fmadd_ps(acc, slack, c_hi),
                            _mm256_load_ps(ghi.add(at)),
                            hi_tiny,
                        );
                        _mm256_store_ps(lower.add(at), lo);
                        // NaN bounds are skipped, as in the AVX-512 pass.
                        *hi_min = _mm256_min_ps(hi, *hi_min);
                        lo_min = _mm256_min_ps(lo, lo_min);
                    }
                }
                let up = self.upper_lanes[label as usize].as_mut_ptr();
                let dn = self.lower_lanes[label as usize].as_mut_ptr();
                for (h, &hi_min) in hi_min.iter().enumerate() {
                    _mm256_storeu_ps(up.add(h * 8), hi_min);
                    _mm256_storeu_ps(dn.add(h * 8), lo_min);
                }
            }
            t1 = _mm256_min_ps(_mm256_min_ps(hi_min[0], hi_min[1]), t1);
        }
        // One horizontal reduction for all labels.
        any.then(|| {
            let mut v = [0.0f32; 8];
            // SAFETY: eight lanes into eight slots.
            unsafe { _mm256_storeu_ps(v.as_mut_ptr(), t1) };
            v.into_iter().fold(f32::INFINITY, f32::min)
        })
    }

    /// [`Flat::keys_pass`] in AVX-512 registers when the CPU has them and the shape fits
    /// (at most 8 dimensions and 7 features), else in portable code.
    #[inline(always)]
    fn keys_pass_best(&mut self, dim: usize, k: usize, bs: usize, be: usize) -> LaneMin {
        #[cfg(target_arch = "x86_64")]
        {
            if dim <= 8 && k <= 7 && std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports AVX-512F (checked just above); the slices hold
                // whole blocks: `xs` has `dim` blocks and `fs` `kstride` blocks per block of
                // `g2`, which `keys_pass_avx512` relies on.
                return unsafe { self.keys_pass_avx512(dim, k, bs, be) };
            }
        }
        self.keys_pass(dim, k, bs, be)
    }

    /// The same computation as [`Flat::keys_pass`], with the same IEEE operations in the same
    /// order, written in AVX-512 intrinsics: left to itself the compiler splits the
    /// eight-lane blocks into 128- and 256-bit pieces.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn keys_pass_avx512(&mut self, dim: usize, k: usize, bs: usize, be: usize) -> LaneMin {
        use std::arch::x86_64::*;
        let kstride = self.kstride;
        let mut qb = [_mm512_setzero_pd(); 8];
        let mut wb = [_mm512_setzero_pd(); 8];
        for j in 0..dim {
            qb[j] = _mm512_set1_pd(self.qv[j]);
            wb[j] = _mm512_set1_pd(self.weights[j]);
        }
        let mut qfb = [_mm512_setzero_si512(); 8];
        for (b, &c) in qfb.iter_mut().zip(&self.qfv[..k]) {
            *b = _mm512_set1_epi64(c as i64);
        }
        // The feature terms for 0..=k mismatches, computed as `Schema::feature_term` does.
        let mut table = [0.0f64; 8];
        for (m, t) in table.iter_mut().enumerate().take(k + 1) {
            let f = m as f64 / k as f64;
            *t = self.feature_weight * f * f;
        }
        // SAFETY (all loads and stores below): block b of `g2`, `d2` and `keys` is in
        // bounds for b < be ≤ blocks; blocks b · dim + j (j < dim) of `xs` and b · kstride + j
        // (j < k ≤ kstride) of `fs` exist because each block of `g2` has that many.
        unsafe {
            let table = _mm512_loadu_pd(table.as_ptr());
            let one = _mm512_set1_epi64(1);
            let step = _mm512_set1_epi64(LANES as i64);
            let mut m = _mm512_set1_pd(f64::INFINITY);
            let mut at = _mm512_set1_epi64(u32::MAX as i64);
            let mut here = _mm512_add_epi64(
                _mm512_set1_epi64((bs * LANES) as i64),
                _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 6, 7),
            );
            let xs = self.xs.as_ptr() as *const f64;
            let fs = self.fs.as_ptr() as *const u8;
            let g2 = self.g2.as_ptr() as *const f64;
            let d2 = self.d2.as_mut_ptr() as *mut f64;
            let keys = self.keys.as_mut_ptr() as *mut f64;
            for b in bs..be {
                let mut acc = _mm512_setzero_pd();
                let xb = xs.add(b * dim * LANES);
                for j in 0..dim {
                    let t = _mm512_sub_pd(_mm512_loadu_pd(xb.add(j * LANES)), qb[j]);
                    acc = _mm512_add_pd(acc, _mm512_mul_pd(wb[j], _mm512_mul_pd(t, t)));
                }
                // The feature-term block of `bounds_pass_avx512`, written out again on purpose:
                // a shared `#[inline]` helper made a 200-point GG decision about 180 ns slower.
                if k > 0 {
                    let fb = fs.add(b * kstride * LANES);
                    let mut mis = _mm512_setzero_si512();
                    for (j, &c) in qfb[..k].iter().enumerate() {
                        let f = _mm512_cvtepu8_epi64(_mm_loadl_epi64(
                            fb.add(j * LANES) as *const __m128i
                        ));
                        let ne = _mm512_cmpneq_epi64_mask(f, c);
                        mis = _mm512_mask_add_epi64(mis, ne, mis, one);
                    }
                    acc = _mm512_add_pd(acc, _mm512_permutexvar_pd(mis, table));
                }
                _mm512_storeu_pd(d2.add(b * LANES), acc);
                let key = _mm512_mul_pd(acc, _mm512_loadu_pd(g2.add(b * LANES)));
                _mm512_storeu_pd(keys.add(b * LANES), key);
                let lt = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(key, m);
                m = _mm512_mask_mov_pd(m, lt, key);
                at = _mm512_mask_mov_epi64(at, lt, here);
                here = _mm512_add_epi64(here, step);
            }
            let mut mo = [0.0f64; LANES];
            let mut ao = [0i64; LANES];
            _mm512_storeu_pd(mo.as_mut_ptr(), m);
            _mm512_storeu_si512(ao.as_mut_ptr() as *mut __m512i, at);
            (mo, ao.map(|a| a as u32))
        }
    }

    /// d², keys and the lane minima of blocks `bs..be`, in one pass.
    #[inline(always)]
    fn keys_pass(&mut self, dim: usize, k: usize, bs: usize, be: usize) -> LaneMin {
        let kstride = self.kstride;
        let kf = k as f64;
        let wf = self.feature_weight;
        let qv = &self.qv[..dim];
        let wv = &self.weights[..dim];
        let qfv = &self.qfv[..kstride];
        let mut m = [f64::INFINITY; LANES];
        let mut at = [u32::MAX; LANES];
        let mut here: [u32; LANES] = std::array::from_fn(|l| (bs * LANES + l) as u32);
        let blocks = self.xs[bs * dim..be * dim]
            .chunks_exact(dim)
            .zip(self.fs[bs * kstride..be * kstride].chunks_exact(kstride))
            .zip(self.g2[bs..be].iter())
            .zip(self.d2[bs..be].iter_mut().zip(self.keys[bs..be].iter_mut()));
        for (((xb, fb), g), (d2o, ko)) in blocks {
            let mut acc = [0.0f64; LANES];
            for (x, (&qj, &wj)) in xb.iter().zip(qv.iter().zip(wv)) {
                for l in 0..LANES {
                    let t = x[l] - qj;
                    acc[l] += wj * (t * t);
                }
            }
            if k > 0 {
                let mut mis = [0u32; LANES];
                for (f, &c) in fb.iter().zip(qfv) {
                    for l in 0..LANES {
                        mis[l] += (f[l] != c) as u32;
                    }
                }
                // The same operations as `Schema::feature_term`.
                for l in 0..LANES {
                    let f = mis[l] as f64 / kf;
                    acc[l] += wf * f * f;
                }
            }
            *d2o = acc;
            let mut key = [0.0f64; LANES];
            for l in 0..LANES {
                key[l] = acc[l] * g[l];
                // Strictly smaller: each lane keeps its earliest position among equal keys.
                let lt = key[l] < m[l];
                m[l] = if lt { key[l] } else { m[l] };
                at[l] = if lt { here[l] } else { at[l] };
                here[l] += LANES as u32;
            }
            *ko = key;
        }
        (m, at)
    }

    /// The smallest (key, position) of positions `s..e` from their lane minima; `None` when
    /// every key is NaN.
    #[inline(always)]
    fn reduce(&self, lanes: &LaneMin, s: usize, e: usize) -> Option<(f64, usize)> {
        // Two branch-free passes (smallest key, then the lowest position holding it) instead
        // of one with a data-dependent branch per lane. A lane without a finite key has
        // position u32::MAX and key +∞, so it never lowers the minimum; among lanes sharing
        // the minimum, the lowest position is the lowest id (ids ascend inside a label).
        let (kmin, pmin) = lane_reduce(lanes);
        if pmin != u32::MAX {
            return Some((kmin, pmin as usize));
        }
        // No finite key: the nearest is the first point whose key is +∞, if any.
        (s..e)
            .find(|&p| !self.keys[p / LANES][p % LANES].is_nan())
            .map(|p| (self.keys[p / LANES][p % LANES], p))
    }

    /// The N nearest of `label` from the keys of phase 1. The N smallest lane minima are N
    /// distinct points, so the N-th smallest key is at most the N-th smallest lane minimum:
    /// only blocks holding a key up to that bound are looked at point by point.
    #[inline(always)]
    fn phase2(&self, label: u8, lanes: &LaneMin, tops: &mut Tops) {
        let lab = label as usize;
        // Lanes without a point hold +∞, so when fewer than N lanes hold one the bound is +∞.
        let bound = nth_smallest(&lanes.0, tops.n);
        let (s, e) = self.ranges[lab];
        let (bs, be) = (s as usize / LANES, (e as usize).div_ceil(LANES));
        let mut t = bound;
        for (b, ks) in self.keys[bs..be].iter().enumerate() {
            // One comparison mask per block (a single vector compare where the CPU has
            // one); NaN keys (excluded, masked, padding) fail it.
            let mut hits = le_mask(ks, t);
            // Lanes in ascending order are positions in ascending order, so ties on the key
            // are offered lowest id first.
            while hits != 0 {
                let l = hits.trailing_zeros() as usize;
                hits &= hits - 1;
                let key = ks[l];
                if key > t {
                    continue;
                }
                let p = (bs + b) * LANES + l;
                let id = self.perm[p];
                if !tops.admits(lab, key, id) {
                    continue;
                }
                tops.insert(
                    lab,
                    Entry {
                        key,
                        d2: self.d2[p / LANES][l],
                        g2: self.g2[p / LANES][l],
                        id,
                    },
                );
                t = tops.threshold(lab).min(bound);
            }
        }
    }
}

/// The n-th smallest of eight keys (+∞ for n > 8), duplicates counted separately.
#[inline(always)]
fn nth_smallest(keys: &Block, n: usize) -> f64 {
    if n > LANES {
        return f64::INFINITY;
    }
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F, checked just above.
            return unsafe { nth_smallest_avx512(keys, n) };
        }
    }
    nth_smallest_portable(keys, n)
}

fn nth_smallest_portable(keys: &Block, n: usize) -> f64 {
    let mut vals = *keys;
    for i in 0..n {
        let mut at = i;
        for j in i + 1..LANES {
            if vals[j] < vals[at] {
                at = j;
            }
        }
        vals.swap(i, at);
    }
    vals[n - 1]
}

/// [`nth_smallest`] in AVX-512: n − 1 times, the smallest lane (the first of equal ones) is
/// replaced by +∞; then the smallest remaining lane is the answer. Branch-free, where the
/// scalar selection mispredicts on random keys.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn nth_smallest_avx512(keys: &Block, n: usize) -> f64 {
    use std::arch::x86_64::*;
    // SAFETY: the array holds exactly eight lanes.
    unsafe {
        let inf = _mm512_set1_pd(f64::INFINITY);
        let mut m = _mm512_loadu_pd(keys.as_ptr());
        for _ in 1..n {
            let k = _mm512_reduce_min_pd(m);
            let eq = _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(m, _mm512_set1_pd(k));
            m = _mm512_mask_mov_pd(m, eq & eq.wrapping_neg(), inf);
        }
        _mm512_reduce_min_pd(m)
    }
}

/// Bit l set when lane l of `keys` is ≤ t (NaN lanes never are): one vector compare where the
/// CPU has AVX-512.
#[inline(always)]
fn le_mask(keys: &Block, t: f64) -> u32 {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F, checked just above.
            return unsafe { le_mask_avx512(keys, t) };
        }
    }
    le_mask_portable(keys, t)
}

fn le_mask_portable(keys: &Block, t: f64) -> u32 {
    let mut hits = 0u32;
    for (l, &key) in keys.iter().enumerate() {
        hits |= ((key <= t) as u32) << l;
    }
    hits
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn le_mask_avx512(keys: &Block, t: f64) -> u32 {
    use std::arch::x86_64::*;
    // SAFETY: the array holds exactly eight lanes.
    unsafe {
        let k = _mm512_loadu_pd(keys.as_ptr());
        _mm512_cmp_pd_mask::<_CMP_LE_OQ>(k, _mm512_set1_pd(t)) as u32
    }
}

/// The smallest lane key and the lowest position holding it (`u32::MAX` when no lane holds a
/// finite key), in vector registers where the CPU has AVX-512: in scalar code the sixteen
/// dependent compares and selects cost more than the eight-lane pass that produced them.
#[inline(always)]
fn lane_reduce(lanes: &LaneMin) -> (f64, u32) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F, checked just above.
            return unsafe { lane_reduce_avx512(lanes) };
        }
    }
    lane_reduce_portable(lanes)
}

fn lane_reduce_portable(lanes: &LaneMin) -> (f64, u32) {
    let mut kmin = f64::INFINITY;
    for &key in &lanes.0 {
        kmin = if key < kmin { key } else { kmin };
    }
    let mut pmin = u32::MAX;
    for (&key, &p) in lanes.0.iter().zip(&lanes.1) {
        let c = if key == kmin { p } else { u32::MAX };
        pmin = pmin.min(c);
    }
    (kmin, pmin)
}

/// [`lane_reduce`] in AVX-512: a horizontal minimum, one compare, one masked minimum.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn lane_reduce_avx512(lanes: &LaneMin) -> (f64, u32) {
    use std::arch::x86_64::*;
    // SAFETY: both arrays hold exactly eight lanes.
    unsafe {
        let m = _mm512_loadu_pd(lanes.0.as_ptr());
        let at = _mm512_cvtepu32_epi64(_mm256_loadu_si256(lanes.1.as_ptr() as *const __m256i));
        let kmin = _mm512_reduce_min_pd(m);
        // Lanes without a finite key hold +∞ and position u32::MAX, so they can only be
        // chosen when every lane is such a lane, and then the position says "none".
        let eq = _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(m, _mm512_set1_pd(kmin));
        let pmin = _mm512_mask_reduce_min_epu64(eq, at);
        // No lane equal (kmin is NaN only if every lane is): the empty mask's identity.
        (kmin, pmin.min(u32::MAX as u64) as u32)
    }
}

/// The smallest of the eight lane minima (+∞ when no lane holds a finite key).
#[inline(always)]
fn lane_min_key(lanes: &LaneMin) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F, checked just above.
            return unsafe { lane_min_key_avx512(lanes) };
        }
    }
    lane_reduce_portable(lanes).0
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn lane_min_key_avx512(lanes: &LaneMin) -> f64 {
    use std::arch::x86_64::*;
    // SAFETY: the array holds exactly eight lanes.
    unsafe { _mm512_reduce_min_pd(_mm512_loadu_pd(lanes.0.as_ptr())) }
}

/// The smallest f32 at least `x`, for x ≥ 0 (+∞ above f32's range; NaN stays NaN).
/// Branch-free: the Q row's scale factors pass through here on every state change, and a
/// branch on which way `as` rounded is a coin toss for the predictor.
#[inline(always)]
fn f32_up(x: f64) -> f32 {
    let f = x as f32;
    f32::from_bits(f.to_bits() + ((f as f64) < x) as u32)
}

/// The largest f32 at most `x`, for x ≥ 0 (f32::MAX above f32's range; NaN stays NaN).
#[inline(always)]
fn f32_down(x: f64) -> f32 {
    let f = x as f32;
    f32::from_bits(f.to_bits() - ((f as f64) > x) as u32)
}

/// G⁻ of the AVX2 pre-filter for a g² > 0 (NaN stays NaN): the f32 below the one nearest to
/// y = fl(g² · (1 − 2⁻²⁰)), 0 staying 0 and +∞ giving f32::MAX. At most g² · (1 − 2⁻²¹), the
/// factor that pays for the two roundings to nearest of the pass's lower bound (see
/// [`Flat::bounds_pass_avx2`]):
///
/// - The f32 n nearest to y has no f32 strictly between itself and y, so the one below it is
///   at most y: if n ≤ y it is below n, and if n > y and it were above y it would be nearer.
///   This holds in f32's subnormal range too, and for n = +∞ (y at least halfway above
///   f32::MAX), whose predecessor is f32::MAX < y.
/// - y is within 2⁻⁵³ of g² · (1 − 2⁻²⁰), and (1 − 2⁻²⁰)(1 + 2⁻⁵³) < 1 − 2⁻²¹.
///
/// One product, one conversion and an integer step: a Q update computes this for every entry
/// it writes, where rounding down by converting back and comparing, twice, cost about a
/// tenth of the update.
#[inline(always)]
const fn g2_lower(g2: f64) -> f32 {
    let n = (g2 * (1.0 - 1.0 / 1_048_576.0)) as f32;
    f32::from_bits(n.to_bits().saturating_sub(1))
}

/// The AVX2 pre-filter's f32 bounds (G⁻, G⁺) of a g² ≥ 0: G⁻ = [`g2_lower`], G⁺ = [`f32_up`],
/// for [`QTable::set`] to store with the entry. Only the AVX2 pass reads them, so on any
/// other CPU this is (0, 0) and a Q update skips the roundings (about 11 ns a point on an
/// EPYC of the first Zen generation).
pub(crate) fn scale_bounds(g2: f64) -> (f32, f32) {
    if Isa::current() == Some(Isa::Avx2) {
        (g2_lower(g2), f32_up(g2))
    } else {
        (0.0, 0.0)
    }
}

/// [`g2_lower`] of 1, the g² of a point whose Q is C.
const G_LO_ONE: f32 = g2_lower(1.0);

/// The per-position f32 bounds of g² in wide blocks, from the f64 blocks (NaN stays NaN).
fn wide_scales(g2: &[Block], bound: fn(f64) -> f32) -> Aligned<Wide> {
    let flat = g2.as_flattened();
    let mut out = Aligned::filled([f32::NAN; WIDE], flat.len().div_ceil(WIDE));
    for (p, &g) in flat.iter().enumerate() {
        out[p / WIDE][p % WIDE] = bound(g);
    }
    out
}

/// Bit l set when lane l of `v` is ≤ t (NaN lanes never are).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn le_mask16_avx512(v: &Wide, t: f32) -> u32 {
    use std::arch::x86_64::*;
    // SAFETY: the array holds exactly sixteen lanes.
    unsafe {
        let k = _mm512_loadu_ps(v.as_ptr());
        _mm512_cmp_ps_mask::<_CMP_LE_OQ>(k, _mm512_set1_ps(t)) as u32
    }
}

/// [`le_mask16_avx512`] in AVX2: two compares, two sign masks.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn le_mask16_avx2(v: &Wide, t: f32) -> u32 {
    use std::arch::x86_64::*;
    let t = _mm256_set1_ps(t);
    // SAFETY: the array holds exactly sixteen lanes.
    unsafe {
        let lo = _mm256_cmp_ps::<_CMP_LE_OQ>(_mm256_loadu_ps(v.as_ptr()), t);
        let hi = _mm256_cmp_ps::<_CMP_LE_OQ>(_mm256_loadu_ps(v.as_ptr().add(8)), t);
        (_mm256_movemask_ps(lo) as u32) | ((_mm256_movemask_ps(hi) as u32) << 8)
    }
}

/// [`nth_smallest16_avx512`] in AVX2: the smallest remaining value is found, and every lane
/// holding it is counted and replaced by +∞, until n lanes have been counted. The paper's
/// N = 3 takes at most three rounds of a dozen vector instructions, where
/// a network that passes all sixteen lanes through N sorted slots took about 290.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
fn nth_smallest16_avx2(v: &Wide, n: usize) -> f32 {
    use std::arch::x86_64::*;
    if n == 0 || n > WIDE {
        return f32::INFINITY;
    }
    let inf = _mm256_set1_ps(f32::INFINITY);
    // SAFETY: the array holds exactly sixteen lanes.
    let (mut a, mut b) = unsafe {
        (
            _mm256_loadu_ps(v.as_ptr()),
            _mm256_loadu_ps(v.as_ptr().add(8)),
        )
    };
    // NaN lanes count as +∞.
    a = _mm256_blendv_ps(a, inf, _mm256_cmp_ps::<_CMP_UNORD_Q>(a, a));
    b = _mm256_blendv_ps(b, inf, _mm256_cmp_ps::<_CMP_UNORD_Q>(b, b));
    let mut counted = 0usize;
    loop {
        let m = _mm256_min_ps(a, b);
        let m = _mm_min_ps(_mm256_castps256_ps128(m), _mm256_extractf128_ps::<1>(m));
        let m = _mm_min_ps(m, _mm_shuffle_ps::<0b01_00_11_10>(m, m));
        let m = _mm_min_ps(m, _mm_shuffle_ps::<0b10_11_00_01>(m, m));
        let smallest = _mm_cvtss_f32(m);
        // Every lane left is +∞: fewer than n finite lanes, so the n-th smallest is +∞.
        if smallest == f32::INFINITY {
            return f32::INFINITY;
        }
        let m = _mm256_broadcastss_ps(m);
        let (ea, eb) = (
            _mm256_cmp_ps::<_CMP_EQ_OQ>(a, m),
            _mm256_cmp_ps::<_CMP_EQ_OQ>(b, m),
        );
        counted +=
            (_mm256_movemask_ps(ea).count_ones() + _mm256_movemask_ps(eb).count_ones()) as usize;
        if counted >= n {
            return smallest;
        }
        a = _mm256_blendv_ps(a, inf, ea);
        b = _mm256_blendv_ps(b, inf, eb);
    }
}

/// The n-th smallest of sixteen lanes (1 ≤ n ≤ 16), duplicates counted separately, with NaN
/// lanes taken as +∞ (the pre-filter's lane minima never are NaN; as a bound on a key, +∞ is
/// always safe). +∞ also answers an n outside 1..=16.
///
/// Each lane's rank (how many lanes are smaller, or equal and earlier) is counted against
/// the fifteen rotations of the vector; the lane of rank n − 1 holds the answer. The fifteen
/// steps are independent, so they overlap, where removing the smallest lane n − 1 times
/// chains n horizontal reductions one after another. Without NaN the ranks are exactly
/// 0..=15, one per lane.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn nth_smallest16_avx512(v: &Wide, n: usize) -> f32 {
    use std::arch::x86_64::*;
    // SAFETY: the array holds exactly sixteen lanes.
    let x = unsafe { _mm512_loadu_ps(v.as_ptr()) };
    let x = _mm512_mask_mov_ps(
        x,
        _mm512_cmp_ps_mask::<_CMP_UNORD_Q>(x, x),
        _mm512_set1_ps(f32::INFINITY),
    );
    let one = _mm512_set1_epi32(1);
    let mut rank = _mm512_setzero_si512();
    // Rotation R puts lane (i + R) mod 16 beside lane i; that lane comes before lane i
    // exactly when i ≥ 16 − R.
    macro_rules! step {
        ($($r:literal)*) => {$(
            let y = _mm512_castsi512_ps(_mm512_alignr_epi32::<$r>(
                _mm512_castps_si512(x),
                _mm512_castps_si512(x),
            ));
            let lt = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(y, x);
            let eq = _mm512_mask_cmp_ps_mask::<_CMP_EQ_OQ>(u16::MAX << (16 - $r), y, x);
            rank = _mm512_mask_add_epi32(rank, lt, rank, one);
            rank = _mm512_mask_add_epi32(rank, eq, rank, one);
        )*};
    }
    step!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15);
    let hit = _mm512_cmpeq_epi32_mask(rank, _mm512_set1_epi32(n as i32 - 1));
    let lane = hit.trailing_zeros() as usize;
    match v.get(lane) {
        Some(&a) if !a.is_nan() => a,
        _ => f32::INFINITY,
    }
}

/// The sum of eight values as a tree of additions (depth three, not a chain of seven).
#[inline(always)]
fn pairwise8(v: &[f64; 8]) -> f64 {
    ((v[0] + v[1]) + (v[2] + v[3])) + ((v[4] + v[5]) + (v[6] + v[7]))
}

/// Lane minima of already computed keys (after a point mask removed some).
fn lane_min(keys: &[Block], bs: usize) -> LaneMin {
    let mut m = [f64::INFINITY; LANES];
    let mut at = [u32::MAX; LANES];
    for (b, ks) in keys.iter().enumerate() {
        for l in 0..LANES {
            let lt = ks[l] < m[l];
            m[l] = if lt { ks[l] } else { m[l] };
            at[l] = if lt {
                ((bs + b) * LANES + l) as u32
            } else {
                at[l]
            };
        }
    }
    (m, at)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DataPoint, Params, Schema};

    /// Every pre-filter this CPU can run (the AVX-512 pass, the AVX2 pass, which an AVX-512
    /// CPU runs too) returns exactly what the exact pass returns: the label and the N best
    /// entries, bit for bit, over Q states with rewarded and punished points, exclusions and
    /// label masks, for the paper's two shapes and a generic one. Without this, a host with
    /// AVX-512 would never run the AVX2 pass in the tests, nor one without it the AVX-512 pass.
    #[test]
    fn every_pre_filter_matches_the_exact_pass() {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            // Vacuous on a CPU with neither pass (none the project has run on).
            let mut isas = Vec::new();
            if has!("avx512f") && has!("popcnt") {
                isas.push(Isa::Avx512);
            }
            if has!("avx2") && has!("fma") && has!("popcnt") {
                isas.push(Isa::Avx2);
            }
            if isas.is_empty() {
                eprintln!("every_pre_filter_matches_the_exact_pass: skipped, no AVX2 or AVX-512");
            }
            let mut next = crate::testutil::lcg(17);
            let schemas = [
                Schema::paper_global(2),
                Schema::paper_local(2),
                Schema::new(vec![3.0, 0.5, 1.0], 2, 1.0, 2).unwrap(),
            ];
            let params = Params::default();
            for schema in schemas {
                let (dim, k) = (schema.dim(), schema.feature_count());
                for n in [1usize, 37, 300, 1500] {
                    let mut db = Database::new(schema.clone());
                    for _ in 0..n {
                        // Half-integer coordinates: ties on the key are frequent.
                        let x: Vec<f64> = (0..dim).map(|_| next(40) as f64 * 0.5).collect();
                        let f: Vec<u8> = (0..k).map(|_| next(3) as u8).collect();
                        let label = [0u8, 0, 1, 3, 3, 3, 4][next(7) as usize];
                        db.push(DataPoint {
                            continuous: &x,
                            features: &f,
                            label,
                            outcome: &[0.0, 1.0],
                        })
                        .unwrap();
                    }
                    let mut q = QTable::new(&params);
                    for s in 0..4u64 {
                        for _ in 0..(n / 4).min(30) {
                            let p = PointId(next(n as u64) as u32);
                            let v = next(20_000) as f64 - 15_000.0;
                            q.set(StateKey(s), p, v).unwrap();
                        }
                    }
                    let mut exact = Flat::build_for(&db, None);
                    let mut fast: Vec<Flat> = isas
                        .iter()
                        .map(|&i| Flat::build_for(&db, Some(i)))
                        .collect();
                    let mut tops = Tops::new(3);
                    for _ in 0..60 {
                        let x: Vec<f64> = (0..dim).map(|_| next(80) as f64 * 0.25).collect();
                        let f: Vec<u8> = (0..k).map(|_| next(3) as u8).collect();
                        let state = StateKey(next(5));
                        let excluded = [PointId(next(n as u64) as u32)];
                        let labels = [LabelSet::ALL, LabelSet::ALL.without(3), LabelSet(1 << 4)]
                            [next(3) as usize];
                        tops.clear(labels);
                        exact.refresh(&q, state);
                        let want = exact.search(labels, &x, &f, &excluded, None, &mut tops);
                        let want_list = want.map(|l| tops.list(l as usize).to_vec());
                        for flat in &mut fast {
                            tops.clear(labels);
                            flat.refresh(&q, state);
                            let got = flat.search(labels, &x, &f, &excluded, None, &mut tops);
                            let got_list = got.map(|l| tops.list(l as usize).to_vec());
                            assert_eq!(got, want, "{:?} n = {n}", flat.isa);
                            assert_eq!(got_list, want_list, "{:?} n = {n}", flat.isa);
                            // The pre-filter answered, not the exact pass it falls back to
                            // when the query's magnitudes leave its range.
                            assert!(flat.prefilter_error(flat.dim).is_some());
                        }
                    }
                }
            }
        }
    }

    /// Eight keys from a small set, so that ties, +∞ and NaN lanes are frequent.
    fn keys(seed: &mut u64) -> Block {
        let pool = [0.0, 1.0, 1.0, 2.5, 7.0, 1e300, f64::INFINITY, f64::NAN];
        std::array::from_fn(|_| {
            *seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            pool[(*seed >> 61) as usize]
        })
    }

    /// The n-th smallest of sixteen lanes by its definition: NaN counts as +∞, duplicates
    /// count separately, and an n outside 1..=16 answers +∞.
    fn nth_smallest16_definition(v: &Wide, n: usize) -> f32 {
        let mut sorted: Vec<f32> = v
            .iter()
            .map(|&a| if a.is_nan() { f32::INFINITY } else { a })
            .collect();
        sorted.sort_by(f32::total_cmp);
        sorted
            .get(n.wrapping_sub(1))
            .copied()
            .unwrap_or(f32::INFINITY)
    }

    /// `f32_up` gives the smallest f32 at or above its argument, across f32's range.
    #[test]
    fn f32_up_rounds_up() {
        let mut seed = 9u64;
        for _ in 0..100_000 {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            // Non-negative doubles spread over every exponent f32 has, and beyond.
            let x = f64::from_bits((seed >> 2) & 0x47ff_ffff_ffff_ffff).abs();
            let up = f32_up(x);
            assert!(up as f64 >= x, "{x:e} -> {up:e}");
            assert!(up == 0.0 || (up.next_down() as f64) < x, "{x:e} -> {up:e}");
        }
        assert_eq!(f32_up(0.0), 0.0);
        assert_eq!(f32_up(1.0), 1.0);
        assert_eq!(f32_up(f64::INFINITY), f32::INFINITY);
        assert_eq!(f32_up(1e300), f32::INFINITY);
        assert_eq!(f32_up(1e-300), f32::from_bits(1));
        assert!(f32_up(f64::NAN).is_nan());
    }

    /// CPUID signatures of known parts: only the first Zen generation (and Hygon's copy of
    /// it) scans flat to the lower limit.
    #[test]
    fn half_width_avx2_is_the_first_zen_generation() {
        let amd = b"AuthenticAMD";
        // EPYC 7601 (Zen, family 17h model 01h), Ryzen 7 2700X (Zen+, model 08h), EPYC 7742
        // (Zen 2, model 31h), EPYC 7763 (Zen 3, family 19h), a Xeon and a Hygon C86.
        assert!(avx2_at_half_width(amd, 0x0080_0F12));
        assert!(avx2_at_half_width(amd, 0x0080_0F82));
        assert!(!avx2_at_half_width(amd, 0x0083_0F10));
        assert!(!avx2_at_half_width(amd, 0x00A0_0F11));
        assert!(!avx2_at_half_width(b"GenuineIntel", 0x0005_0657));
        assert!(avx2_at_half_width(b"HygonGenuine", 0x0090_0F01));
    }

    /// `f32_down` gives the largest f32 at or below its argument, and the AVX2 pre-filter's
    /// bounds of g² bracket it: G⁻ ≤ g² (1 − 2⁻²¹) and G⁺ ≥ g².
    #[test]
    fn g2_bounds_bracket_g2() {
        let mut seed = 11u64;
        for _ in 0..100_000 {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let x = f64::from_bits((seed >> 2) & 0x47ff_ffff_ffff_ffff).abs();
            let down = f32_down(x);
            assert!((down as f64) <= x, "{x:e} -> {down:e}");
            assert!(
                down == f32::MAX || (down.next_up() as f64) > x,
                "{x:e} -> {down:e}"
            );
            let lo = g2_lower(x) as f64;
            assert!(lo <= x * (1.0 - 2f64.powi(-21)), "{x:e} -> {lo:e}");
            // Not needlessly loose: within 2⁻¹⁸ of g² across f32's normal range.
            if (f32::MIN_POSITIVE as f64..f32::MAX as f64).contains(&x) {
                assert!(lo >= x * (1.0 - 2f64.powi(-18)), "{x:e} -> {lo:e}");
            }
            assert!(f32_up(x) as f64 >= x);
        }
        assert_eq!(G_LO_ONE, 1.0 - 17.0 / 16_777_216.0);
        assert_eq!(g2_lower(1e300), f32::MAX);
        assert_eq!(g2_lower(1e-300), 0.0);
        assert_eq!(f32_down(1e300), f32::MAX);
        assert_eq!(f32_down(1e-300), 0.0);
        assert!(g2_lower(f64::NAN).is_nan());
    }

    /// The AVX2 helpers of the pre-filter give what the definitions give, on ties, +∞ and NaN.
    #[test]
    fn avx2_helpers_match_definitions() {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if !(has!("avx2") && has!("popcnt")) {
                eprintln!("avx2_helpers_match_definitions: skipped, no AVX2");
                return;
            }
            let mut seed = 7u64;
            for _ in 0..20_000 {
                let k = keys(&mut seed);
                let k2 = keys(&mut seed);
                let v: Wide = std::array::from_fn(|l| if l < 8 { k[l] } else { k2[l - 8] } as f32);
                for n in 0..=WIDE + 1 {
                    let want = nth_smallest16_definition(&v, n);
                    // SAFETY: AVX2 and POPCNT were detected above.
                    assert_eq!(unsafe { nth_smallest16_avx2(&v, n) }, want, "{v:?} {n}");
                }
                for t in [0.0f32, 1.0, 2.5, f32::MAX, f32::INFINITY] {
                    // SAFETY: as above.
                    let fast = unsafe { le_mask16_avx2(&v, t) };
                    let slow = (0..WIDE).fold(0u32, |m, l| m | (((v[l] <= t) as u32) << l));
                    assert_eq!(fast, slow, "{v:?} {t}");
                }
            }
        }
    }

    /// The portable lane helpers (what a CPU without AVX-512 runs) give what their
    /// definitions say, on every CPU.
    #[test]
    fn portable_helpers_match_their_definitions() {
        let mut seed = 11u64;
        for _ in 0..20_000 {
            let k = keys(&mut seed);
            // Lane minima never hold NaN: a lane without a point holds +∞.
            let keys: Block = k.map(|v| if v.is_nan() { f64::INFINITY } else { v });
            let positions: [u32; LANES] = std::array::from_fn(|l| (l * 5 % 8) as u32);
            let mut sorted = keys;
            sorted.sort_by(f64::total_cmp);
            for n in 1..=LANES {
                assert_eq!(
                    nth_smallest_portable(&keys, n),
                    sorted[n - 1],
                    "{keys:?} {n}"
                );
            }
            let smallest = sorted[0];
            let first_at = (0..LANES)
                .filter(|&l| keys[l] == smallest)
                .map(|l| positions[l])
                .min();
            let (kmin, pmin) = lane_reduce_portable(&(keys, positions));
            assert_eq!((kmin, Some(pmin)), (smallest, first_at), "{keys:?}");
            for t in [0.0, 1.0, 2.5, 1e300, f64::INFINITY] {
                // NaN lanes (from the raw keys) are never within a bound.
                let want: u32 = (0..LANES)
                    .filter(|&l| !k[l].is_nan() && k[l] <= t)
                    .map(|l| 1 << l)
                    .sum();
                assert_eq!(le_mask_portable(&k, t), want, "{k:?} {t}");
            }
        }
    }

    /// The AVX-512 helpers of the flat scan give what their portable versions give (checked
    /// against their definitions above).
    #[test]
    fn vector_helpers_match_portable() {
        #[cfg(target_arch = "x86_64")]
        {
            if !std::arch::is_x86_feature_detected!("avx512f") {
                eprintln!("vector_helpers_match_portable: skipped, no AVX-512");
                return;
            }
            let mut seed = 5u64;
            for _ in 0..20_000 {
                let mut k = keys(&mut seed);
                // Lane minima never hold NaN: a lane without a point holds +∞ and u32::MAX.
                let lanes: LaneMin = (
                    k.map(|v| if v.is_nan() { f64::INFINITY } else { v }),
                    std::array::from_fn(|l| {
                        if k[l].is_nan() || k[l] == f64::INFINITY {
                            u32::MAX
                        } else {
                            (l * 3 % 8) as u32
                        }
                    }),
                );
                // SAFETY: AVX-512F was detected above.
                let fast = unsafe { lane_reduce_avx512(&lanes) };
                let slow = lane_reduce_portable(&lanes);
                assert_eq!(fast.1, slow.1, "{lanes:?}");
                assert!(fast.0 == slow.0 || fast.1 == u32::MAX, "{lanes:?}");
                for n in 1..=LANES {
                    // SAFETY: as above.
                    let fast = unsafe { nth_smallest_avx512(&lanes.0, n) };
                    assert_eq!(fast, nth_smallest_portable(&lanes.0, n), "{lanes:?} {n}");
                }
                // The f32 helpers of the pre-filter: on the same lanes twice over, and on raw
                // keys whose NaN lanes count as +∞; an n outside 1..=16 gets +∞.
                let wide: Wide = std::array::from_fn(|l| lanes.0[l % LANES] as f32);
                let raw: Wide = std::array::from_fn(|l| k[(l * 5) % LANES] as f32);
                for v in [wide, raw] {
                    for n in 0..=WIDE + 1 {
                        let want = nth_smallest16_definition(&v, n);
                        // SAFETY: as above.
                        assert_eq!(unsafe { nth_smallest16_avx512(&v, n) }, want, "{v:?} {n}");
                    }
                }
                let wk: Wide = std::array::from_fn(|l| k[l % LANES] as f32);
                for t in [0.0f32, 1.0, 2.5, f32::MAX, f32::INFINITY] {
                    // SAFETY: as above.
                    let fast = unsafe { le_mask16_avx512(&wk, t) };
                    let slow = (0..WIDE).fold(0u32, |m, l| m | (((wk[l] <= t) as u32) << l));
                    assert_eq!(fast, slow, "{wk:?} {t}");
                }
                k[0] = keys(&mut seed)[1];
                for t in [0.0, 1.0, 2.5, 1e300, f64::INFINITY] {
                    // SAFETY: as above.
                    let fast = unsafe { le_mask_avx512(&k, t) };
                    assert_eq!(fast, le_mask_portable(&k, t), "{k:?} {t}");
                }
            }
        }
    }
}
