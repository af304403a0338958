//! The memory-based policy: primitive selection by nearest neighbour, subgoal generation by
//! kernel regression (equation 1), Q-scaled distances (equation 2) and the Q update (equation 3).

use crate::database::{Database, Label, LabelSet, PointId};
use crate::error::{Error, Result, check_finite, check_len};
use crate::index::{Entry, Index, Tops, before};
use crate::params::Params;
use crate::qtable::{QTable, StateKey};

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

/// Scale factors of the current state, cached so the search never calls `exp`.
#[derive(Debug, Clone)]
struct ScaleCache {
    state: Option<StateKey>,
    generation: u64,
    /// g² by tree position: 1 for Q = C, > 1 for Q < C, NaN for points that were moved to
    /// `boosted` (the tree must not return them; their key would break its bounds).
    g2: Vec<f64>,
    touched: Vec<u32>,
    /// (tree position, g²) of the points with Q > C in the current state.
    boosted: Vec<(u32, f64)>,
}

/// Scratch space reused by every decision, so a decision allocates nothing.
#[derive(Debug, Clone)]
struct Scratch {
    tops: Tops,
    leaf_epoch: Vec<u32>,
    epoch: u32,
    feature_terms: Vec<f64>,
    stack: Vec<(u32, f64)>,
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
    index: Index,
    cache: ScaleCache,
    scratch: Scratch,
}

impl Policy {
    /// A policy over `db` with every Q value at C; `params` are validated.
    pub fn new(db: Database, params: Params) -> Result<Self> {
        let q = QTable::new(params.initial_q);
        Self::with_q_table(db, params, q)
    }

    /// A policy over `db` with existing Q values (their initial value is taken from `params`).
    pub fn with_q_table(db: Database, params: Params, q: QTable) -> Result<Self> {
        params.validate()?;
        if q.initial() != params.initial_q {
            return Err(Error::InvalidParameter {
                name: "initial_q",
                value: format!("table {} vs params {}", q.initial(), params.initial_q),
                reason: "the Q table's initial value must equal C",
            });
        }
        for s in q.states() {
            for &(p, v) in q.row(s) {
                db.check_point(PointId(p))?;
                check_finite("q value", &[v])?;
            }
        }
        let index = Index::build(&db);
        let n = db.len();
        let k = db.schema().feature_count();
        let feature_terms = (0..=k).map(|m| db.schema().feature_term(m)).collect();
        Ok(Self {
            cache: ScaleCache {
                state: None,
                generation: 0,
                g2: vec![1.0; n],
                touched: Vec::new(),
                boosted: Vec::new(),
            },
            scratch: Scratch {
                tops: Tops::new(params.neighbours),
                leaf_epoch: vec![0; index.nodes.len()],
                epoch: 0,
                feature_terms,
                stack: Vec::with_capacity(64),
            },
            db,
            params,
            q,
            index,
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

    /// The Q table, for direct edits (e.g. clearing it between trials).
    pub fn q_table_mut(&mut self) -> &mut QTable {
        &mut self.q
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
        self.refresh_cache(query.state);
        let labels = LabelSet(query.effective_labels().0 & self.db.label_set().0);
        if labels.is_empty() || self.db.is_empty() {
            return Ok(false);
        }
        let s = &mut self.scratch;
        s.tops.clear(labels);
        s.epoch = s.epoch.wrapping_add(1);
        if s.epoch == 0 {
            s.leaf_epoch.iter_mut().for_each(|e| *e = 0);
            s.epoch = 1;
        }
        let ctx = Ctx {
            index: &self.index,
            w: self.db.schema().weights(),
            q: query.continuous,
            qf: query.features,
            excluded: query.excluded,
            point_mask: query.point_mask,
            g2: &self.cache.g2,
            feature_terms: &s.feature_terms,
        };
        // Phase 1: the nearest applicable point, by scaled distance, over every applicable label.
        // The per-label N-best lists fill up on the way, which seeds phase 2.
        let mut best: Option<(Entry, u8)> = None;
        for &(p, g2) in &self.cache.boosted {
            let lab = self.index.labels[p as usize];
            if !labels.contains(lab) {
                continue;
            }
            let id = self.index.perm[p as usize];
            if !ctx.allowed(id) {
                continue;
            }
            let d2 = ctx.point_d2(p as usize);
            let e = Entry {
                key: d2 * g2,
                d2,
                id,
            };
            offer(&mut s.tops, &mut best, lab, e);
        }
        ctx.phase1(
            labels,
            &mut s.tops,
            &mut best,
            &mut s.leaf_epoch,
            s.epoch,
            &mut s.stack,
        );
        let Some((_, label)) = best else {
            return Ok(false);
        };
        // Phase 2: the N nearest of the chosen label; leaves already scanned are skipped.
        ctx.phase2(label, &mut s.tops, &s.leaf_epoch, s.epoch, &mut s.stack);
        let list = s.tops.list(label as usize);
        fill_decision(
            &self.db,
            &self.params,
            &self.q,
            query.state,
            label,
            list,
            out,
        );
        Ok(true)
    }

    fn check_query(&self, query: &Query<'_>) -> Result<()> {
        let s = self.db.schema();
        check_len("continuous", s.dim(), query.continuous.len())?;
        check_len("features", s.feature_count(), query.features.len())?;
        check_finite("continuous", query.continuous)?;
        if let Some(m) = query.point_mask {
            check_len("point_mask", self.db.len(), m.len())?;
        }
        for &p in query.excluded {
            self.db.check_point(p)?;
        }
        Ok(())
    }

    fn refresh_cache(&mut self, state: StateKey) {
        let c = &mut self.cache;
        if c.state == Some(state) && c.generation == self.q.generation() {
            return;
        }
        for &p in &c.touched {
            c.g2[p as usize] = 1.0;
        }
        c.touched.clear();
        c.boosted.clear();
        for &(id, v) in self.q.row(state) {
            let Some(&p) = self.index.pos.get(id as usize) else {
                continue;
            };
            let g = self.params.scale_factor(v);
            let g2 = g * g;
            if g2 < 1.0 {
                c.boosted.push((p, g2));
                c.g2[p as usize] = f64::NAN;
            } else {
                c.g2[p as usize] = g2;
            }
            c.touched.push(p);
        }
        c.state = Some(state);
        c.generation = self.q.generation();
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
        if !reward.is_finite() {
            return Err(Error::NotFiniteValue {
                what: "reward",
                value: reward,
            });
        }
        let v = match next {
            Next::Terminal => 0.0,
            Next::Decision(d) => {
                for nb in &d.neighbours {
                    self.db
                        .check_point(nb.point)
                        .map_err(|_| Error::ForeignDecision { point: nb.point.0 })?;
                }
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
        for nb in &decision.neighbours {
            self.db
                .check_point(nb.point)
                .map_err(|_| Error::ForeignDecision { point: nb.point.0 })?;
            if !nb.weight.is_finite() {
                return Err(Error::NotFiniteValue {
                    what: "neighbour weight",
                    value: nb.weight,
                });
            }
        }
        let target = reward + self.params.gamma * v;
        for nb in &decision.neighbours {
            let old = self.q.get(decision.state, nb.point);
            let new = old + nb.weight * (target - old);
            self.q.set(decision.state, nb.point, new);
        }
        Ok(target)
    }

    pub(crate) fn parts(&self) -> (&Database, &Params, &QTable) {
        (&self.db, &self.params, &self.q)
    }
}

fn fill_decision(
    db: &Database,
    params: &Params,
    q: &QTable,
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
    let mut sum = 0.0;
    for e in list {
        // Relative to the nearest key, so the ratio survives kernel underflow; equal keys
        // (including two infinite ones) give exactly 1.
        let rel = if e.key == k0 { 0.0 } else { e.key - k0 };
        let w = (-rel / params.delta).exp();
        sum += w;
        let g = params.scale_factor(q.get(state, PointId(e.id)));
        out.neighbours.push(Neighbour {
            point: PointId(e.id),
            distance: e.d2.sqrt(),
            scale: g,
            scaled_distance: e.key.sqrt(),
            kernel: params.kernel_of_squared(e.key),
            weight: w,
        });
    }
    for nb in &mut out.neighbours {
        nb.weight /= sum;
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

#[inline]
fn offer(tops: &mut Tops, best: &mut Option<(Entry, u8)>, lab: u8, e: Entry) {
    if tops.admits(lab as usize, e.key, e.id) {
        tops.insert(lab as usize, e);
        match best {
            Some((b, _)) if !before(e.key, e.id, b) => {}
            _ => *best = Some((e, lab)),
        }
    }
}

struct Ctx<'a> {
    index: &'a Index,
    w: &'a [f64],
    q: &'a [f64],
    qf: &'a [u8],
    excluded: &'a [PointId],
    point_mask: Option<&'a [bool]>,
    g2: &'a [f64],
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

    /// d² of the point at tree position `p`, in the same operation order as
    /// [`crate::Schema::squared_distance`].
    fn point_d2(&self, p: usize) -> f64 {
        let ix = self.index;
        let leaf = ix.leaf_of(p);
        let (s, e) = (ix.nodes[leaf].start as usize, ix.nodes[leaf].end as usize);
        let len = e - s;
        let mut d2 = 0.0;
        for j in 0..ix.dim {
            let t = ix.xs[s * ix.dim + j * len + (p - s)] - self.q[j];
            d2 += self.w[j] * (t * t);
        }
        d2 + self.feature_terms[self.mismatches(p)]
    }

    #[inline]
    fn mismatches(&self, p: usize) -> usize {
        let k = self.index.k;
        let f = &self.index.feats[p * k..p * k + k];
        f.iter().zip(self.qf).filter(|(a, b)| a != b).count()
    }

    /// Keys of every point in leaf `node` into `out` (NaN for points handled elsewhere).
    #[inline]
    fn leaf_keys(&self, node: usize, d2s: &mut [f64; crate::index::LEAF_SIZE]) -> (usize, usize) {
        let ix = self.index;
        let (s, e) = (ix.nodes[node].start as usize, ix.nodes[node].end as usize);
        let len = e - s;
        let d2s = &mut d2s[..len];
        d2s.iter_mut().for_each(|v| *v = 0.0);
        let block = &ix.xs[s * ix.dim..e * ix.dim];
        for j in 0..ix.dim {
            let col = &block[j * len..(j + 1) * len];
            let (qj, wj) = (self.q[j], self.w[j]);
            for (acc, &x) in d2s.iter_mut().zip(col) {
                let t = x - qj;
                *acc += wj * (t * t);
            }
        }
        if ix.k > 0 {
            for (i, acc) in d2s.iter_mut().enumerate() {
                *acc += self.feature_terms[self.mismatches(s + i)];
            }
        }
        (s, e)
    }

    fn phase1(
        &self,
        labels: LabelSet,
        tops: &mut Tops,
        best: &mut Option<(Entry, u8)>,
        leaf_epoch: &mut [u32],
        epoch: u32,
        stack: &mut Vec<(u32, f64)>,
    ) {
        let ix = self.index;
        let mut d2s = [0.0; crate::index::LEAF_SIZE];
        stack.clear();
        stack.push((0, 0.0));
        while let Some((node, lb)) = stack.pop() {
            let nd = &ix.nodes[node as usize];
            if nd.labels & labels.0 == 0 {
                continue;
            }
            if let Some((b, _)) = best
                && lb > b.key
            {
                continue;
            }
            if nd.left == 0 {
                let (s, e) = self.leaf_keys(node as usize, &mut d2s);
                for p in s..e {
                    let lab = ix.labels[p];
                    if !labels.contains(lab) {
                        continue;
                    }
                    let d2 = d2s[p - s];
                    let key = d2 * self.g2[p];
                    let id = ix.perm[p];
                    // NaN keys mark boosted points, which the list in `boosted` already offered.
                    if key.is_nan() || !tops.admits(lab as usize, key, id) {
                        continue;
                    }
                    if !self.allowed(id) {
                        continue;
                    }
                    offer(tops, best, lab, Entry { key, d2, id });
                }
                leaf_epoch[node as usize] = epoch;
                continue;
            }
            let (l, r) = (nd.left as usize, nd.right as usize);
            let lbl = ix.bound(l, self.q, self.qf, self.w, self.feature_terms);
            let lbr = ix.bound(r, self.q, self.qf, self.w, self.feature_terms);
            // Push the farther child first so the nearer one is searched first.
            if lbl <= lbr {
                stack.push((r as u32, lbr));
                stack.push((l as u32, lbl));
            } else {
                stack.push((l as u32, lbl));
                stack.push((r as u32, lbr));
            }
        }
    }

    fn phase2(
        &self,
        label: u8,
        tops: &mut Tops,
        leaf_epoch: &[u32],
        epoch: u32,
        stack: &mut Vec<(u32, f64)>,
    ) {
        let ix = self.index;
        let bit = 1u64 << label;
        let lab = label as usize;
        let mut d2s = [0.0; crate::index::LEAF_SIZE];
        stack.clear();
        stack.push((0, 0.0));
        while let Some((node, lb)) = stack.pop() {
            let nd = &ix.nodes[node as usize];
            if nd.labels & bit == 0 || lb > tops.threshold(lab) {
                continue;
            }
            if nd.left == 0 {
                if leaf_epoch[node as usize] == epoch {
                    continue;
                }
                let (s, e) = self.leaf_keys(node as usize, &mut d2s);
                for p in s..e {
                    if ix.labels[p] != label {
                        continue;
                    }
                    let d2 = d2s[p - s];
                    let key = d2 * self.g2[p];
                    let id = ix.perm[p];
                    if key.is_nan() || !tops.admits(lab, key, id) {
                        continue;
                    }
                    if !self.allowed(id) {
                        continue;
                    }
                    tops.insert(lab, Entry { key, d2, id });
                }
                continue;
            }
            let (l, r) = (nd.left as usize, nd.right as usize);
            let lbl = ix.bound(l, self.q, self.qf, self.w, self.feature_terms);
            let lbr = ix.bound(r, self.q, self.qf, self.w, self.feature_terms);
            if lbl <= lbr {
                stack.push((r as u32, lbr));
                stack.push((l as u32, lbl));
            } else {
                stack.push((l as u32, lbl));
                stack.push((r as u32, lbr));
            }
        }
    }
}
