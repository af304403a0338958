//! The memory-based policy: primitive selection by nearest neighbour, subgoal generation by
//! kernel regression (equation 1), Q-scaled distances (equation 2) and the Q update (equation 3).

use crate::database::{Database, Label, LabelSet, PointId};
use crate::error::{Error, Result, check_coordinates, check_finite, check_len};
use crate::index::{Entry, FANOUT, Index, LEAF, LEAF_SIZE, NO_ROOT, Tops, before};
use crate::memory::Aligned;
use crate::params::Params;
use crate::qtable::{QTable, StateKey};
use crate::scan::{Flat, flat_limit};

/// One question to the memory: the query point, the state s whose Q values scale distances,
/// and what may not be chosen.
#[derive(Debug, Clone, Copy)]
pub struct Query<'a> {
    /// The continuous part of the query q (same dimensions and units as the points).
    pub continuous: &'a [f64],
    /// The categorical features of the query (empty when the schema has none).
    pub features: &'a [u8],
    /// The Q-table state s: a discretised global state (GG, LG) or a local state (LL).
    pub state: StateKey,
    /// The labels applicable now (Section II-A); points of other labels are not considered.
    pub applicable: LabelSet,
    /// A label locked out now (the Corner rule), on top of `applicable`.
    pub locked_out: Option<Label>,
    /// Points that may not be used now (no point twice in a row).
    pub excluded: &'a [PointId],
    /// Per-point applicability, indexed by [`PointId::index`]; `false` removes the point.
    pub point_mask: Option<&'a [bool]>,
}

impl<'a> Query<'a> {
    /// A query with every label applicable and nothing excluded.
    pub fn new(continuous: &'a [f64], features: &'a [u8], state: StateKey) -> Self {
        Self {
            continuous,
            features,
            state,
            applicable: LabelSet::ALL,
            locked_out: None,
            excluded: &[],
            point_mask: None,
        }
    }

    /// Restricts the applicable labels.
    pub fn applicable(mut self, labels: LabelSet) -> Self {
        self.applicable = labels;
        self
    }

    /// Locks a label out.
    pub fn locked_out(mut self, label: Option<Label>) -> Self {
        self.locked_out = label;
        self
    }

    /// Excludes points (e.g. the point used last).
    pub fn excluding(mut self, points: &'a [PointId]) -> Self {
        self.excluded = points;
        self
    }

    /// Restricts the applicable points.
    pub fn point_mask(mut self, mask: &'a [bool]) -> Self {
        self.point_mask = Some(mask);
        self
    }

    /// The labels really searched: applicable minus the locked-out one.
    pub fn effective_labels(&self) -> LabelSet {
        match self.locked_out {
            Some(l) => self.applicable.without(l),
            None => self.applicable,
        }
    }
}

/// A point used in the regression, with its distances and kernel weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    /// The data point.
    pub point: PointId,
    /// d(x_i, q), the weighted distance without Q.
    pub distance: f64,
    /// The scale factor exp((C − Q(s, x_i))/β) of equation 2.
    pub scale: f64,
    /// d̂ = d · scale, the distance used for selection and regression.
    pub scaled_distance: f64,
    /// K(d̂) = exp(−d̂²/δ). May underflow to 0 for far points; `weight` does not.
    pub kernel: f64,
    /// K(d̂_i) / Σ_j K(d̂_j) over the neighbours used: the weight of equation 1 and the learning
    /// rate of equation 3. Computed relative to the nearest point, so it is exact even when
    /// every kernel value underflows.
    pub weight: f64,
}

/// The answer to a [`Query`]: the primitive, the point that chose it, the N nearest points of that
/// primitive and the regressed subgoal parameters.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Decision {
    /// The primitive type: the label of the nearest applicable point.
    pub label: Label,
    /// The nearest applicable point (also `neighbours[0]`).
    pub chosen: PointId,
    /// The state s the decision was made in (where equation 3 will update Q).
    pub state: StateKey,
    /// The points of `label` used in the regression, nearest first (at most N; fewer when
    /// the label has fewer applicable points).
    pub neighbours: Vec<Neighbour>,
    /// ŷ(q) of equation 1: the kernel-weighted mean of the neighbours' outcomes.
    pub outcome: Vec<f64>,
}

/// What follows a performed primitive, for equation 3.
#[derive(Debug, Clone, Copy)]
pub enum Next<'a> {
    /// A terminal state (the marble fell into a hole, or the goal): its Q value is 0.
    Terminal,
    /// The decision made in the next state ŝ: max Q(ŝ, x̂) is the kernel-weighted sum of
    /// the Q values of its neighbours (see [`Policy::expected_value`]).
    Decision(&'a Decision),
    /// A next-state value the caller computed itself.
    Value(f64),
}

/// Scale factors of the current state, laid out for the search so it never calls `exp`.
#[derive(Debug, Clone)]
struct ScaleCache {
    state: Option<StateKey>,
    generation: u64,
    /// g² by position in the per-label trees: 1 for Q = C, > 1 for Q < C, NaN for points
    /// that were moved to `boosted` (the trees must not return them; their key would break
    /// their bounds).
    g2: Aligned<f64>,
    /// The same by position in the shared tree.
    g2_shared: Aligned<f64>,
    /// Bit c set when a position in 8c..8c + 8 of the per-label trees (of the shared tree)
    /// has a g² other than 1 in the cached state: a leaf without one uses d² as its key and
    /// never reads its scale factors, which at 2 000 000 points would be four more cache
    /// lines from memory for each leaf.
    scaled: Vec<u64>,
    scaled_shared: Vec<u64>,
    /// Positions written for the cached state (per-label trees, shared tree).
    touched: Vec<[u32; 2]>,
    /// The points with Q > C in the current state.
    boosted: Vec<BoostedPoint>,
    /// Their continuous parts and features, copied from the database's rows when the state
    /// changes: read from the tree's leaf blocks they would cost a cache miss per dimension
    /// in a large database, on every decision.
    boosted_x: Vec<f64>,
    boosted_f: Vec<u8>,
}

/// A point taken out of the trees for the current state (Q > C), with what a decision asks of
/// it, so that a decision reads none of the trees' per-position arrays for it: in a large
/// database each of those reads is a trip to memory.
#[derive(Debug, Clone, Copy)]
struct BoostedPoint {
    id: u32,
    label: Label,
    g2: f64,
}

/// Scratch space reused by every decision, so a decision allocates nothing.
#[derive(Debug, Clone)]
struct Scratch {
    tops: Tops,
    feature_terms: Vec<f64>,
    stack: Vec<(u32, f64)>,
    /// The boosted points' (label, entry) of the current query, computed once for both phases.
    boosted: Vec<(u8, Entry)>,
}

/// The memory-based policy: a database of observed primitives, its search index, the Q table
/// and the parameters of equations 1-3.
///
/// See the crate docs for an example.
#[derive(Debug, Clone)]
pub struct Policy {
    db: Database,
    params: Params,
    q: QTable,
    /// One k-d tree per label (phase 2: the N nearest of the chosen label).
    index: Index,
    /// One k-d tree over every point (phase 1: the nearest applicable point).
    shared: Index,
    /// Point id → its positions in `index` and in `shared`, side by side: a state change
    /// looks both up for every point of the Q row, and one line from memory serves both.
    positions: Aligned<[u32; 2]>,
    /// The flat scan, for databases of at most [`flat_limit`] points.
    flat: Option<Flat>,
    /// Search the trees even when the flat scan exists (tests of the trees).
    tree_only: bool,
    /// The Q table was lent out by [`Policy::q_table_mut`]: it is checked again (C, β, its
    /// points) before the next decision or update uses it.
    q_edited: bool,
    labels_present: LabelSet,
    cache: ScaleCache,
    scratch: Scratch,
}

/// A Q table fits a policy: made for its C and β, naming only points of its database, every
/// value finite.
fn check_q_table(db: &Database, params: &Params, q: &QTable) -> Result<()> {
    if q.initial() != params.initial_q {
        return Err(Error::InvalidParameter {
            name: "initial_q",
            value: format!("table {} vs params {}", q.initial(), params.initial_q),
            reason: "the Q table's initial value must equal C",
        });
    }
    if q.beta() != params.beta {
        return Err(Error::InvalidParameter {
            name: "beta",
            value: format!("table {} vs params {}", q.beta(), params.beta),
            reason: "the Q table's scale factors must use the policy's β",
        });
    }
    for s in q.states() {
        for e in q.row(s) {
            db.check_point(e.point)?;
            check_finite("q value", &[e.value])?;
        }
    }
    Ok(())
}

impl Policy {
    /// A policy over `db` with every Q value at C; `params` are validated.
    pub fn new(db: Database, params: Params) -> Result<Self> {
        let q = QTable::new(&params);
        Self::with_q_table(db, params, q)
    }

    /// A policy over `db` with existing Q values; the table must have been made for the same
    /// C and β.
    pub fn with_q_table(db: Database, params: Params, q: QTable) -> Result<Self> {
        params.validate()?;
        crate::database::check_outcome_dim(db.schema().outcome_dim())?;
        check_q_table(&db, &params, &q)?;
        let index = Index::build(&db, true);
        let shared = Index::build(&db, false);
        let n = db.len();
        let mut positions = Aligned::filled([u32::MAX; 2], n);
        for (tree, ix) in [&index, &shared].into_iter().enumerate() {
            for (p, &id) in ix.perm.iter().enumerate() {
                positions[id as usize][tree] = p as u32;
            }
        }
        let k = db.schema().feature_count();
        let feature_terms = (0..=k).map(|m| db.schema().feature_term(m)).collect();
        Ok(Self {
            cache: ScaleCache {
                state: None,
                generation: 0,
                g2: Aligned::filled(1.0, n),
                g2_shared: Aligned::filled(1.0, n),
                scaled: vec![0; n.div_ceil(SCALED_CHUNK * 64)],
                scaled_shared: vec![0; n.div_ceil(SCALED_CHUNK * 64)],
                touched: Vec::new(),
                boosted: Vec::new(),
                boosted_x: Vec::new(),
                boosted_f: Vec::new(),
            },
            scratch: Scratch {
                tops: Tops::new(params.neighbours),
                feature_terms,
                stack: Vec::with_capacity(64),
                boosted: Vec::new(),
            },
            labels_present: db.label_set(),
            flat: (n <= flat_limit()).then(|| Flat::build(&db)),
            tree_only: false,
            q_edited: false,
            db,
            params,
            q,
            index,
            shared,
            positions,
        })
    }

    /// The database.
    pub fn database(&self) -> &Database {
        &self.db
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The Q table.
    pub fn q_table(&self) -> &QTable {
        &self.q
    }

    /// The Q table, for direct edits (e.g. clearing it between trials, or replacing it). The
    /// cached scale factors are dropped, and the next decision or update checks the table again
    /// (made for this policy's C and β, naming only points of the database) and fails if not.
    pub fn q_table_mut(&mut self) -> &mut QTable {
        // A table put in its place may carry the same change count as the one the caches were
        // laid out from.
        self.cache.state = None;
        if let Some(flat) = &mut self.flat {
            flat.invalidate();
        }
        self.q_edited = true;
        &mut self.q
    }

    /// Checks the Q table again after [`Policy::q_table_mut`] lent it out.
    fn check_edited_q_table(&mut self) -> Result<()> {
        if self.q_edited {
            check_q_table(&self.db, &self.params, &self.q)?;
            self.q_edited = false;
        }
        Ok(())
    }

    /// Q(s, x).
    pub fn q_value(&self, state: StateKey, point: PointId) -> f64 {
        self.q.get(state, point)
    }

    /// Selects a primitive and regresses its subgoal parameters; `None` when no point is
    /// applicable. Allocates the result; [`Policy::decide_into`] reuses one.
    pub fn decide(&mut self, query: &Query<'_>) -> Result<Option<Decision>> {
        let mut out = Decision::default();
        Ok(self.decide_into(query, &mut out)?.then_some(out))
    }

    /// Like [`Policy::decide`], writing into `out` (its buffers are reused); returns `false`
    /// (and leaves `out` untouched) when no point is applicable.
    pub fn decide_into(&mut self, query: &Query<'_>, out: &mut Decision) -> Result<bool> {
        self.check_query(query)?;
        self.check_edited_q_table()?;
        let labels = LabelSet(query.effective_labels().0 & self.labels_present.0);
        if labels.is_empty() {
            return Ok(false);
        }
        let flat = self
            .flat
            .as_mut()
            .filter(|f| f.suits(query.point_mask.is_some()));
        if let (Some(flat), false) = (flat, self.tree_only) {
            flat.refresh(&self.q, query.state);
            let s = &mut self.scratch;
            s.tops.clear(labels);
            let Some(label) = flat.search(
                labels,
                query.continuous,
                query.features,
                query.excluded,
                query.point_mask,
                &mut s.tops,
            ) else {
                return Ok(false);
            };
            let list = s.tops.list(label as usize);
            fill_decision(&self.db, &self.params, query.state, label, list, out);
            return Ok(true);
        }
        self.refresh_cache(query.state);
        let s = &mut self.scratch;
        s.tops.clear(labels);
        let ctx = Ctx {
            index: &self.index,
            g2: &self.cache.g2,
            scaled: &self.cache.scaled,
            scaled_shared: &self.cache.scaled_shared,
            shared: &self.shared,
            g2_shared: &self.cache.g2_shared,
            w: self.db.schema().weights(),
            q: query.continuous,
            qf: query.features,
            excluded: query.excluded,
            point_mask: query.point_mask,
            feature_terms: &s.feature_terms,
        };
        let c = &self.cache;
        let boosted = Boosted {
            points: &c.boosted,
            xs: &c.boosted_x,
            fs: &c.boosted_f,
        };
        ctx.boosted_entries(&boosted, labels, &mut s.boosted);
        let Some(label) = ctx.search(labels, &s.boosted, &mut s.tops, &mut s.stack) else {
            return Ok(false);
        };
        let list = s.tops.list(label as usize);
        fill_decision(&self.db, &self.params, query.state, label, list, out);
        Ok(true)
    }

    /// Makes every decision search the k-d trees, even for a database small enough for the
    /// flat scan (both give identical results; this exists so tests can check the trees on
    /// small databases).
    #[doc(hidden)]
    pub fn search_trees_only(&mut self, yes: bool) {
        self.tree_only = yes;
    }

    fn check_query(&self, query: &Query<'_>) -> Result<()> {
        let s = self.db.schema();
        check_len("continuous", s.dim(), query.continuous.len())?;
        check_len("features", s.feature_count(), query.features.len())?;
        check_coordinates("continuous", query.continuous)?;
        if let Some(m) = query.point_mask {
            check_len("point_mask", self.db.len(), m.len())?;
        }
        for &p in query.excluded {
            self.db.check_point(p)?;
        }
        Ok(())
    }

    fn refresh_cache(&mut self, state: StateKey) {
        if self.cache.state == Some(state) && self.cache.generation == self.q.generation() {
            return;
        }
        let row = self.q.row(state);
        // In a large database every point of the row costs trips to memory: its positions,
        // then its two scale factors and, when boosted, its label and row. Asking for all
        // positions (and labels) first, then for every other line the loop below will touch,
        // puts those trips side by side where the loop would take them in turn. A tree that
        // stays in cache gains nothing from the requests, as from the search's look-ahead
        // (the same test).
        if self.index.prefetch_ahead {
            self.request_row(row);
        }
        let c = &mut self.cache;
        for &[p, ps] in &c.touched {
            c.g2[p as usize] = 1.0;
            c.g2_shared[ps as usize] = 1.0;
            set_scaled(&mut c.scaled, p, false);
            set_scaled(&mut c.scaled_shared, ps, false);
        }
        c.touched.clear();
        c.boosted.clear();
        c.boosted_x.clear();
        c.boosted_f.clear();
        for e in row {
            let Some(&[p, ps]) = self.positions.get(e.point.index()) else {
                continue;
            };
            let g2 = if e.scale2 < 1.0 {
                c.boosted.push(BoostedPoint {
                    id: e.point.0,
                    label: self.db.label(e.point),
                    g2: e.scale2,
                });
                c.boosted_x.extend_from_slice(self.db.continuous(e.point));
                c.boosted_f.extend_from_slice(self.db.features(e.point));
                f64::NAN
            } else {
                e.scale2
            };
            c.g2[p as usize] = g2;
            c.g2_shared[ps as usize] = g2;
            set_scaled(&mut c.scaled, p, true);
            set_scaled(&mut c.scaled_shared, ps, true);
            c.touched.push([p, ps]);
        }
        c.state = Some(state);
        c.generation = self.q.generation();
    }

    /// Asks for the lines a state change to `row` will read and write: first every point's
    /// positions (and a boosted point's label), then its scale factors' lines and a boosted
    /// point's row.
    fn request_row(&self, row: &[crate::qtable::QEntry]) {
        let c = &self.cache;
        let labels = self.db.labels();
        for e in row {
            if let Some(at) = self.positions.get(e.point.index()) {
                prefetch(at);
                if e.scale2 < 1.0 {
                    prefetch(&labels[e.point.index()]);
                }
            }
        }
        for e in row {
            if let Some(&[p, ps]) = self.positions.get(e.point.index()) {
                prefetch(&c.g2[p as usize]);
                prefetch(&c.g2_shared[ps as usize]);
                if e.scale2 < 1.0 {
                    prefetch(self.db.continuous(e.point));
                    prefetch(self.db.features(e.point));
                }
            }
        }
    }

    /// The next state's expected max Q of equation 3: Σ_i Q(ŝ, x̂_i) · K(d̂_i)/Σ_j K(d̂_j) over
    /// the neighbours of the decision made in ŝ, with today's Q values. The greedy choice of that
    /// decision (nearest by Q-scaled distance) is what realises the max.
    pub fn expected_value(&self, next: &Decision) -> f64 {
        next.neighbours
            .iter()
            .map(|nb| nb.weight * self.q.get(next.state, nb.point))
            .sum()
    }

    /// Equation 3 for every point the decision used:
    /// Q(s, x_m) ← Q(s, x_m) + α_m · [r + γ · V(ŝ) − Q(s, x_m)], with α_m the neighbour's weight,
    /// V(ŝ) from `next` (0 when terminal). Returns the target r + γ · V(ŝ).
    pub fn update(&mut self, decision: &Decision, reward: f64, next: Next<'_>) -> Result<f64> {
        self.check_edited_q_table()?;
        if !reward.is_finite() {
            return Err(Error::NotFiniteValue {
                what: "reward",
                value: reward,
            });
        }
        let v = match next {
            Next::Terminal => 0.0,
            Next::Decision(d) => {
                self.check_decision(d)?;
                self.expected_value(d)
            }
            Next::Value(v) => v,
        };
        if !v.is_finite() {
            return Err(Error::NotFiniteValue {
                what: "next value",
                value: v,
            });
        }
        self.check_decision(decision)?;
        for nb in &decision.neighbours {
            if !nb.weight.is_finite() {
                return Err(Error::NotFiniteValue {
                    what: "neighbour weight",
                    value: nb.weight,
                });
            }
        }
        let target = reward + self.params.gamma * v;
        // Every new value is computed, and found finite, before the first is written: a target
        // near f64::MAX must not leave the row half updated.
        let mut new = [0.0; crate::MAX_NEIGHBOURS];
        let Some(updates) = new.get_mut(..decision.neighbours.len()) else {
            return Err(Error::InvalidParameter {
                name: "neighbours",
                value: decision.neighbours.len().to_string(),
                reason: "a decision holds at most MAX_NEIGHBOURS neighbours",
            });
        };
        for (u, nb) in updates.iter_mut().zip(&decision.neighbours) {
            let old = self.q.get(decision.state, nb.point);
            *u = old + nb.weight * (target - old);
            if !u.is_finite() {
                return Err(Error::NotFiniteValue {
                    what: "updated q value",
                    value: *u,
                });
            }
        }
        for (u, nb) in updates.iter().zip(&decision.neighbours) {
            self.q.set(decision.state, nb.point, *u)?;
        }
        Ok(target)
    }

    /// A decision this policy could have made: its points are in the database and carry the
    /// decision's label (a decision of another policy of the same size would otherwise update
    /// Q values of unrelated points without a word).
    fn check_decision(&self, d: &Decision) -> Result<()> {
        for nb in &d.neighbours {
            self.db
                .check_point(nb.point)
                .map_err(|_| Error::ForeignDecision { point: nb.point.0 })?;
            let point_label = self.db.label(nb.point);
            if point_label != d.label {
                return Err(Error::MismatchedDecision {
                    point: nb.point.0,
                    point_label,
                    label: d.label,
                });
            }
        }
        Ok(())
    }

    pub(crate) fn parts(&self) -> (&Database, &Params, &QTable) {
        (&self.db, &self.params, &self.q)
    }
}

fn fill_decision(
    db: &Database,
    params: &Params,
    state: StateKey,
    label: Label,
    list: &[Entry],
    out: &mut Decision,
) {
    out.label = label;
    out.chosen = PointId(list[0].id);
    out.state = state;
    out.neighbours.clear();
    let k0 = list[0].key;
    // K(d̂_i) = K(d̂_0) · exp(−(d̂_i² − d̂_0²)/δ): one exp for the nearest, one per other
    // neighbour, and the ratios survive even when every kernel value underflows.
    let kernel0 = params.kernel_of_squared(k0);
    let mut sum = 0.0;
    for (i, e) in list.iter().enumerate() {
        // Equal keys (including two infinite ones) give exactly 1.
        let w = if i == 0 || e.key == k0 {
            1.0
        } else {
            crate::params::exp_or_underflow(-(e.key - k0) / params.delta)
        };
        sum += w;
        out.neighbours.push(Neighbour {
            point: PointId(e.id),
            distance: e.d2.sqrt(),
            scale: e.g2.sqrt(),
            scaled_distance: e.key.sqrt(),
            kernel: kernel0 * w,
            weight: w,
        });
    }
    let inv = 1.0 / sum;
    for nb in &mut out.neighbours {
        nb.weight *= inv;
    }
    let m = db.schema().outcome_dim();
    out.outcome.clear();
    out.outcome.resize(m, 0.0);
    for nb in &out.neighbours {
        let y = db.outcome(nb.point);
        for (o, &v) in out.outcome.iter_mut().zip(y) {
            *o += nb.weight * v;
        }
    }
}

/// The boosted points of the current state (Q > C, outside the tree), with copies of their rows.
struct Boosted<'a> {
    points: &'a [BoostedPoint],
    xs: &'a [f64],
    fs: &'a [u8],
}

/// Positions per bit of [`ScaleCache::scaled`].
const SCALED_CHUNK: usize = 8;

/// Marks (or clears) the chunk of position `p` as holding a g² other than 1. Clearing every
/// old position before marking the new ones leaves exactly the new ones' chunks marked.
#[inline(always)]
fn set_scaled(bits: &mut [u64], p: u32, on: bool) {
    let c = p as usize / SCALED_CHUNK;
    if let Some(w) = bits.get_mut(c / 64) {
        let m = 1u64 << (c % 64);
        *w = if on { *w | m } else { *w & !m };
    }
}

/// Whether positions `s..e` (a leaf: at most [`LEAF_SIZE`] of them) hold a g² other than 1.
#[inline(always)]
fn leaf_scaled(bits: &[u64], s: usize, e: usize) -> bool {
    if e <= s {
        return false;
    }
    let (c0, c1) = (s / SCALED_CHUNK, (e - 1) / SCALED_CHUNK);
    (c0 / 64..=c1 / 64).any(|w| {
        let lo = if w == c0 / 64 { c0 % 64 } else { 0 };
        let hi = if w == c1 / 64 { c1 % 64 } else { 63 };
        let mask = (u64::MAX >> (63 - hi)) & (u64::MAX << lo);
        bits.get(w).is_some_and(|&b| b & mask != 0)
    })
}

/// The scale factors of leaf positions `s..e`: `g2[s..e]`, or ones when the leaf holds no
/// g² other than 1 in the current state (most leaves), so its own are never read. d² · 1 is
/// d², so the keys are the same either way.
#[inline(always)]
fn leaf_scales<'a>(g2: &'a [f64], scaled: &[u64], s: usize, e: usize) -> &'a [f64] {
    static ONES: [f64; LEAF_SIZE] = [1.0; LEAF_SIZE];
    if leaf_scaled(scaled, s, e) {
        &g2[s..e]
    } else {
        &ONES[..e - s]
    }
}

/// Asks for the lines of leaf `slot` (its record, coordinates, labels and features) when it is the node
/// searched next: in a large database they come from memory, and requesting all of them at
/// once overlaps their latencies where the leaf scan would wait for them in turn. Every
/// address follows from the slot alone: reading the record here to find the leaf's scale
/// factors would stall the expansion on that line (the rare leaf holding a g² other than 1
/// reads its scale factors on demand).
#[inline(always)]
fn prefetch_leaf(ix: &Index, slot: usize) {
    prefetch(&ix.leaves[slot]);
    for chunk in ix.xs[slot * ix.dim * LEAF_SIZE..][..ix.dim * LEAF_SIZE].chunks(8) {
        prefetch(chunk);
    }
    prefetch(&ix.labels[slot * LEAF_SIZE]);
    for chunk in ix.feats[slot * LEAF_SIZE * ix.k..][..LEAF_SIZE * ix.k].chunks(64) {
        prefetch(chunk);
    }
}

/// Asks for the lines of wide node `w`: its children's boxes, feature sets, labels and
/// references.
#[inline(always)]
fn prefetch_wide(ix: &Index, w: usize) {
    let (span, fspan) = (ix.dim * FANOUT, ix.k * FANOUT);
    let boxes = ix.lo[w * span..(w + 1) * span]
        .chunks(16)
        .chain(ix.hi[w * span..(w + 1) * span].chunks(16));
    for chunk in boxes {
        prefetch(chunk);
    }
    for chunk in ix.child_cats[w * fspan..(w + 1) * fspan].chunks(8) {
        prefetch(chunk);
    }
    prefetch(&ix.child_labels[w * FANOUT]);
    prefetch(&ix.children[w * FANOUT]);
}

/// Asks for the cache line holding `*x` (a hint: it never faults, whatever the address).
#[inline(always)]
fn prefetch<T: ?Sized>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        // An empty slice's address is dangling, and a hint for an unmapped page still costs a
        // page walk.
        if std::mem::size_of_val(x) == 0 {
            return;
        }
        // SAFETY: a prefetch is only a hint, which never faults.
        unsafe { _mm_prefetch::<_MM_HINT_T0>(x as *const T as *const i8) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

struct Ctx<'a> {
    /// The per-label trees (phase 2) and the scale factors by their positions.
    index: &'a Index,
    g2: &'a [f64],
    /// The tree over every label (phase 1) and the scale factors by its positions.
    shared: &'a Index,
    g2_shared: &'a [f64],
    /// The chunks of positions with a g² other than 1, of `g2` and of `g2_shared`.
    scaled: &'a [u64],
    scaled_shared: &'a [u64],
    w: &'a [f64],
    q: &'a [f64],
    qf: &'a [u8],
    excluded: &'a [PointId],
    point_mask: Option<&'a [bool]>,
    feature_terms: &'a [f64],
}

impl Ctx<'_> {
    #[inline]
    fn allowed(&self, id: u32) -> bool {
        if self.excluded.iter().any(|p| p.0 == id) {
            return false;
        }
        match self.point_mask {
            Some(m) => m[id as usize],
            None => true,
        }
    }

    /// Features of the query that differ from those of the leaf point at `at` (slot ·
    /// [`LEAF_SIZE`] + offset).
    #[inline]
    fn mismatches(&self, ix: &Index, at: usize) -> usize {
        let k = ix.k;
        let f = &ix.feats[at * k..at * k + k];
        f.iter().zip(self.qf).filter(|(a, b)| a != b).count()
    }

    /// The entries of the boosted points whose label is in `labels` and which the query allows,
    /// with d² in the same operation order as [`crate::Schema::squared_distance`].
    fn boosted_entries(&self, boosted: &Boosted<'_>, labels: LabelSet, out: &mut Vec<(u8, Entry)>) {
        out.clear();
        let (dim, k) = (self.index.dim, self.index.k);
        for (i, &BoostedPoint { id, label: lab, g2 }) in boosted.points.iter().enumerate() {
            if !labels.contains(lab) || !self.allowed(id) {
                continue;
            }
            let x = &boosted.xs[i * dim..(i + 1) * dim];
            let f = &boosted.fs[i * k..(i + 1) * k];
            let mut d2 = 0.0;
            for ((&xj, &qj), &wj) in x.iter().zip(self.q).zip(self.w) {
                let t = xj - qj;
                d2 += wj * (t * t);
            }
            let mis = f.iter().zip(self.qf).filter(|(a, b)| a != b).count();
            let d2 = d2 + self.feature_terms[mis];
            out.push((
                lab,
                Entry {
                    key: d2 * g2,
                    d2,
                    g2,
                    id,
                },
            ));
        }
    }

    /// d² of every point in leaf `slot` into `d2s`, one dimension at a time (vectorisable).
    #[inline(always)]
    fn leaf_keys(
        &self,
        ix: &Index,
        slot: usize,
        d2s: &mut [f64; crate::index::LEAF_SIZE],
    ) -> (usize, usize) {
        let (s, e) = (ix.leaves[slot].start as usize, ix.leaves[slot].end as usize);
        // Whole fixed-length columns: the padding lanes cost nothing extra in a vector and
        // are ignored below.
        *d2s = [0.0; LEAF_SIZE];
        let base = slot * ix.dim * LEAF_SIZE;
        for j in 0..ix.dim {
            let col = &ix.xs[base + j * LEAF_SIZE..][..LEAF_SIZE];
            let (qj, wj) = (self.q[j], self.w[j]);
            for i in 0..LEAF_SIZE {
                let t = col[i] - qj;
                d2s[i] += wj * (t * t);
            }
        }
        if ix.k > 0 {
            for (i, acc) in d2s[..e - s].iter_mut().enumerate() {
                *acc += self.feature_terms[self.mismatches(ix, slot * LEAF_SIZE + i)];
            }
        }
        (s, e)
    }

    /// Whether a point of the leaf whose label is in `allowed` has a key of at most `t`, with
    /// `g2s` their scale factors: one pass, which rejects most leaves. NaN keys (boosted
    /// points) never pass. An "any" rather than the smallest key: an OR of compares has no
    /// chain from point to point, where a running minimum (whose NaN rule keeps the compiler
    /// from splitting it) waits on each comparison in turn.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn leaf_admits(
        &self,
        ix: &Index,
        g2s: &[f64],
        slot: usize,
        (s, e): (usize, usize),
        mixed: bool,
        allowed: u64,
        d2s: &[f64],
        t: f64,
    ) -> bool {
        let mut any = false;
        if mixed {
            let labs = &ix.labels[slot * LEAF_SIZE..][..e - s];
            for ((&d2, &g2), &lab) in d2s[..e - s].iter().zip(g2s).zip(labs) {
                any |= ((allowed >> lab) & 1 != 0) & (d2 * g2 <= t);
            }
        } else {
            for (&d2, &g2) in d2s[..e - s].iter().zip(g2s) {
                any |= d2 * g2 <= t;
            }
        }
        any
    }

    /// Pushes the children of wide node `w` that hold a label of `allowed` and whose bound
    /// does not exceed `t`, nearest on top (searched first, it tightens `t` soonest), and asks
    /// for the nearest one's lines.
    #[inline(always)]
    fn expand(&self, ix: &Index, w: usize, allowed: u64, t: f64, stack: &mut Vec<(u32, f64)>) {
        let lb = ix.child_bounds(w, self.q, self.qf, self.w, self.feature_terms);
        let labels = &ix.child_labels[w * FANOUT..(w + 1) * FANOUT];
        let children = &ix.children[w * FANOUT..(w + 1) * FANOUT];
        let mut keep = [(0u32, 0.0f64); FANOUT];
        let mut n = 0;
        for c in 0..FANOUT {
            if labels[c] & allowed != 0 && lb[c] <= t {
                // Insertion by descending bound.
                let mut i = n;
                while i > 0 && keep[i - 1].1 < lb[c] {
                    keep[i] = keep[i - 1];
                    i -= 1;
                }
                keep[i] = (children[c], lb[c]);
                n += 1;
            }
        }
        let Some(&(next, _)) = keep[..n].last() else {
            return;
        };
        stack.extend_from_slice(&keep[..n]);
        if next & LEAF != 0 {
            prefetch_leaf(ix, (next & !LEAF) as usize);
        } else if ix.prefetch_ahead {
            prefetch_wide(ix, next as usize);
        }
    }

    /// Offers the points of `label` in leaf `slot` to that label's N-best list.
    #[inline(always)]
    fn scan_leaf(
        &self,
        slot: usize,
        label: u8,
        tops: &mut Tops,
        d2s: &mut [f64; crate::index::LEAF_SIZE],
    ) {
        let ix = self.index;
        let lab = label as usize;
        let allowed = 1u64 << label;
        let (s, e) = self.leaf_keys(ix, slot, d2s);
        let g2s = leaf_scales(self.g2, self.scaled, s, e);
        let mixed = ix.leaves[slot].labels != allowed;
        let mut t = tops.threshold(lab);
        if !self.leaf_admits(ix, g2s, slot, (s, e), mixed, allowed, d2s, t) {
            return;
        }
        for p in s..e {
            let d2 = d2s[p - s];
            let g2 = g2s[p - s];
            let key = d2 * g2;
            // NaN keys mark boosted points, which the boosted list already offered.
            if key.is_nan() || key > t || ix.labels[slot * LEAF_SIZE + p - s] != label {
                continue;
            }
            let id = ix.perm[p];
            if !tops.admits(lab, key, id) || !self.allowed(id) {
                continue;
            }
            tops.insert(lab, Entry { key, d2, g2, id });
            t = tops.threshold(lab);
        }
    }

    /// Phase 1 (the nearest applicable point over every applicable label) and phase 2 (the
    /// N nearest of its label), compiled for the best vector instructions the CPU has.
    /// Returns the chosen label; its N-best list is in `tops`.
    fn search(
        &self,
        labels: LabelSet,
        boosted: &[(u8, Entry)],
        tops: &mut Tops,
        stack: &mut Vec<(u32, f64)>,
    ) -> Option<u8> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports AVX-512F, checked just above.
                return unsafe { self.search_avx512(labels, boosted, tops, stack) };
            }
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                return unsafe { self.search_avx2(labels, boosted, tops, stack) };
            }
        }
        self.search_generic(labels, boosted, tops, stack)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn search_avx512(
        &self,
        labels: LabelSet,
        boosted: &[(u8, Entry)],
        tops: &mut Tops,
        stack: &mut Vec<(u32, f64)>,
    ) -> Option<u8> {
        self.search_generic(labels, boosted, tops, stack)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn search_avx2(
        &self,
        labels: LabelSet,
        boosted: &[(u8, Entry)],
        tops: &mut Tops,
        stack: &mut Vec<(u32, f64)>,
    ) -> Option<u8> {
        self.search_generic(labels, boosted, tops, stack)
    }

    #[inline(always)]
    fn search_generic(
        &self,
        labels: LabelSet,
        boosted: &[(u8, Entry)],
        tops: &mut Tops,
        stack: &mut Vec<(u32, f64)>,
    ) -> Option<u8> {
        // Phase 1 tracks only the single best point: it costs one comparison per candidate,
        // where keeping N-best lists for every label would cost an insertion each.
        let mut best: Option<Entry> = None;
        let mut best_label = 0u8;
        // Boosted points (Q > C) first: they are outside the tree for this state. The list
        // holds only applicable labels and allowed points.
        for &(lab, e) in boosted {
            if best.is_none_or(|b| before(e.key, e.id, &b)) {
                best = Some(e);
                best_label = lab;
            }
        }
        self.phase1(labels, &mut best, &mut best_label, stack);
        best?;
        // Phase 2: the N nearest of the chosen label.
        let lab = best_label as usize;
        for &(l, e) in boosted {
            if l == best_label && tops.admits(lab, e.key, e.id) {
                tops.insert(lab, e);
            }
        }
        self.phase2(best_label, tops, stack);
        Some(best_label)
    }

    /// Phase 1's leaf scan: only applicable points that beat the best so far matter.
    #[inline(always)]
    fn scan_leaf_best(
        &self,
        slot: usize,
        allowed: u64,
        best: &mut Option<Entry>,
        best_label: &mut u8,
        d2s: &mut [f64; crate::index::LEAF_SIZE],
    ) {
        let ix = self.shared;
        let (s, e) = self.leaf_keys(ix, slot, d2s);
        let g2s = leaf_scales(self.g2_shared, self.scaled_shared, s, e);
        let mixed = ix.leaves[slot].labels & !allowed != 0;
        let t = best.map_or(f64::INFINITY, |b| b.key);
        if !self.leaf_admits(ix, g2s, slot, (s, e), mixed, allowed, d2s, t) {
            return;
        }
        for p in s..e {
            let d2 = d2s[p - s];
            let g2 = g2s[p - s];
            let key = d2 * g2;
            let lab = ix.labels[slot * LEAF_SIZE + p - s];
            // NaN keys mark boosted points, which were offered from the boosted list.
            if key.is_nan() || (allowed >> lab) & 1 == 0 {
                continue;
            }
            let id = ix.perm[p];
            if best.is_none_or(|b| before(key, id, &b)) && self.allowed(id) {
                *best = Some(Entry { key, d2, g2, id });
                *best_label = lab;
            }
        }
    }

    #[inline(always)]
    fn phase1(
        &self,
        labels: LabelSet,
        best: &mut Option<Entry>,
        best_label: &mut u8,
        stack: &mut Vec<(u32, f64)>,
    ) {
        let ix = self.shared;
        let allowed = labels.0;
        let root = ix.roots[0];
        if root == NO_ROOT {
            return;
        }
        let mut d2s = [0.0; crate::index::LEAF_SIZE];
        stack.clear();
        // 0 bounds every key: a root's own box is not stored (only its children's are).
        stack.push((root, 0.0));
        while let Some((node, lb)) = stack.pop() {
            let t = best.map_or(f64::INFINITY, |b| b.key);
            if lb > t {
                continue;
            }
            if node & LEAF == 0 {
                self.expand(ix, node as usize, allowed, t, stack);
                continue;
            }
            // Only a root is pushed without its labels checked.
            let slot = (node & !LEAF) as usize;
            if ix.leaves[slot].labels & allowed != 0 {
                self.scan_leaf_best(slot, allowed, best, best_label, &mut d2s);
            }
        }
    }

    #[inline(always)]
    fn phase2(&self, label: u8, tops: &mut Tops, stack: &mut Vec<(u32, f64)>) {
        let ix = self.index;
        let lab = label as usize;
        let allowed = 1u64 << label;
        let mut d2s = [0.0; crate::index::LEAF_SIZE];
        let root = ix.roots[lab];
        if root == NO_ROOT {
            return;
        }
        stack.clear();
        stack.push((root, 0.0));
        while let Some((node, lb)) = stack.pop() {
            let t = tops.threshold(lab);
            if lb > t {
                continue;
            }
            if node & LEAF == 0 {
                self.expand(ix, node as usize, allowed, t, stack);
            } else {
                self.scan_leaf((node & !LEAF) as usize, label, tops, &mut d2s);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A leaf is "scaled" exactly when one of its positions was marked and not cleared since,
    /// for leaves that start and end anywhere, across the 64-chunk words too.
    #[test]
    fn scaled_chunks_mark_exactly_the_leaves_holding_a_marked_position() {
        let n = 3 * 64 * SCALED_CHUNK;
        let mut bits = vec![0u64; n.div_ceil(SCALED_CHUNK * 64)];
        let mut seed = 11u64;
        let mut next = |m: usize| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % m as u64) as usize
        };
        for _ in 0..200 {
            let marked: Vec<u32> = (0..4).map(|_| next(n) as u32).collect();
            for &p in &marked {
                set_scaled(&mut bits, p, true);
            }
            for _ in 0..50 {
                let s = next(n);
                let e = (s + next(LEAF_SIZE + 1)).min(n);
                // Chunks are 8 positions wide, so a marked position within the leaf's first
                // and last chunk counts.
                let (c0, c1) = (s / SCALED_CHUNK, e.saturating_sub(1) / SCALED_CHUNK);
                let want = e > s
                    && marked.iter().any(|&p| {
                        let c = p as usize / SCALED_CHUNK;
                        c0 <= c && c <= c1
                    });
                assert_eq!(leaf_scaled(&bits, s, e), want, "{s}..{e} {marked:?}");
            }
            for &p in &marked {
                set_scaled(&mut bits, p, false);
            }
            assert!(bits.iter().all(|&b| b == 0));
        }
        // A position past the bitmap is ignored rather than a panic.
        set_scaled(&mut bits, u32::MAX, true);
        assert!(!leaf_scaled(&bits, n, n + 8));
    }
}
