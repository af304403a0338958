//! The exact search index: one k-d tree over every point's continuous part, in a blocked
//! structure-of-arrays layout, whose pruning bounds stay valid under the Q scale factors and
//! the masks.
//!
//! Why the bounds stay valid: a node's bound is the weighted squared distance from the query to
//! the node's bounding box plus the smallest feature term any of its points can have (from a
//! per-node bitset of the codes present). That bounds d² of every point in the node. The scaled
//! key d̂² = d² · g² is bounded by the same number whenever g ≥ 1, so points whose Q makes g < 1
//! (Q above C: "boosted") are taken out of the tree for the current state and scanned as a short
//! list instead. Masks and exclusions only remove points, so they can only raise the true
//! minimum: a bound of the unmasked node stays a bound.
//!
//! Two indexes, two phases: phase 1 (the nearest applicable point) searches one tree over every
//! label, so it walks a single neighbourhood where one tree per label made it walk one per
//! applicable label (at 2 000 000 points: 9 leaves instead of 22). Phase 2 (the N nearest of
//! the chosen label) searches that label's own tree, whose leaves hold only its points (17
//! leaves, where the shared tree needed 34). Each node keeps the set of labels below it, so a
//! subtree holding no applicable label is skipped without computing its bound.

use crate::database::{Database, LabelSet, MAX_LABELS};
use crate::memory::Aligned;

/// No tree: the label has no point.
pub(crate) const NO_ROOT: u32 = u32::MAX;

/// Points per leaf at most. Small leaves prune well, but a leaf's keys are computed in one
/// vectorised pass and most leaves are rejected by their smallest key, so a leaf costs little
/// per point; 32 measured best from 200 to 2 000 000 points (8, 16 and 64 were slower).
pub(crate) const LEAF_SIZE: usize = 32;

#[derive(Debug, Clone, Copy)]
pub(crate) struct Node {
    pub start: u32,
    pub end: u32,
    /// Children, or 0 for a leaf (node 0 is the first tree's root and never a child).
    pub left: u32,
    pub right: u32,
    /// For a leaf: its slot in the padded coordinate blocks.
    pub slot: u32,
    /// The right child's first child (0 when the right child is a leaf). The left child's
    /// children are at `left + 2` (children are appended in pairs, depth first), so the
    /// search can ask for all four grandchildren's records and boxes when it expands a node.
    pub grand: u32,
    /// The labels of the points below the node (bit l for label l).
    pub labels: u64,
    /// The same for the two children (0 for a leaf), so that choosing which children to
    /// search reads only this node, not two more lines of the node array.
    pub child_labels: [u64; 2],
}

/// The tree and the points reordered into tree order.
#[derive(Debug, Clone)]
pub(crate) struct Index {
    pub dim: usize,
    pub k: usize,
    /// Whether the search asks for grandchildren ahead (see [`Node::grand`]), and a state
    /// change for the lines it will touch: only a tree too large for the caches gains from
    /// either; in a smaller one the requests only cost.
    pub prefetch_grandchildren: bool,
    /// Tree position → point id.
    pub perm: Aligned<u32>,
    /// Continuous parts, blocked per leaf and padded: the leaf in slot `b` stores dimension j
    /// of its points at `(b * dim + j) * LEAF_SIZE ..`, so a leaf is one contiguous block and
    /// every column has the same fixed length, which lets the scan run as whole vectors.
    /// Padding lanes hold 0 and are never read as points.
    pub xs: Aligned<f64>,
    /// Features, position-major.
    pub feats: Aligned<u8>,
    /// Labels by position.
    pub labels: Aligned<u8>,
    /// Node 0 is the (first) root, when there are points.
    pub nodes: Aligned<Node>,
    /// Per label, the root of its tree ([`NO_ROOT`] for none); with one tree for every
    /// label, only meaningful as "node 0 is the root".
    pub roots: [u32; MAX_LABELS],
    /// Per node: lower corner then upper corner (2 · dim values).
    pub bbox: Aligned<f64>,
    /// Per node and feature: bitset of (code mod 64) of the codes present below the node.
    pub catsets: Aligned<u64>,
}

impl Index {
    /// One tree over every point (`per_label` false), or one tree per label (`per_label`
    /// true, the trees' points grouped by label, [`Index::roots`] naming each root).
    pub fn build(db: &Database, per_label: bool) -> Self {
        let dim = db.schema().dim();
        let k = db.schema().feature_count();
        let n = db.len();
        let weights = db.schema().weights().to_vec();
        let mut order: Vec<u32> = (0..n as u32).collect();
        let mut roots = [NO_ROOT; MAX_LABELS];
        if per_label {
            order.sort_by_key(|&id| (db.label(crate::PointId(id)), id));
        }
        // The points' coordinates, features and labels in tree order, moved with `order` at
        // every split: the build then reads them front to back, where looking each point up
        // in the database took a trip to memory per point, level and comparison.
        let mut b = Build {
            w: &weights,
            k,
            rows: order
                .iter()
                .flat_map(|&id| db.continuous(crate::PointId(id)).iter().copied())
                .collect(),
            feats: order
                .iter()
                .flat_map(|&id| db.features(crate::PointId(id)).iter().copied())
                .collect(),
            labels: order
                .iter()
                .map(|&id| db.label(crate::PointId(id)))
                .collect(),
            order,
            nodes: Vec::new(),
            bbox: Vec::new(),
            catsets: Vec::new(),
            keys: Vec::new(),
            spare_rows: Vec::new(),
            spare_feats: Vec::new(),
        };
        let mut start = 0;
        while start < n {
            let label = b.labels[start];
            let mut end = start + 1;
            while end < n && (!per_label || b.labels[end] == label) {
                end += 1;
            }
            let root = b.push(start, end);
            b.split(root, start, end);
            roots[label as usize] = root;
            start = end;
        }
        let Build {
            order,
            rows,
            feats,
            labels,
            mut nodes,
            bbox,
            catsets,
            keys,
            ..
        } = b;
        // Freed before the leaf blocks are allocated, and the rows once they are filled in:
        // the build never holds more than the rows beside one copy of the blocks.
        drop(keys);
        let mut slot = 0usize;
        for node in nodes.iter_mut().filter(|nd| nd.left == 0) {
            node.slot = slot as u32;
            slot += 1;
        }
        let mut xs = Aligned::filled(0.0, slot * dim * LEAF_SIZE);
        for node in nodes.iter().filter(|nd| nd.left == 0) {
            let (s, e) = (node.start as usize, node.end as usize);
            let base = node.slot as usize * dim * LEAF_SIZE;
            for (off, x) in rows[s * dim..e * dim].chunks_exact(dim.max(1)).enumerate() {
                for (j, &v) in x.iter().enumerate() {
                    xs[base + j * LEAF_SIZE + off] = v;
                }
            }
        }
        drop(rows);
        Self {
            dim,
            k,
            prefetch_grandchildren: nodes.len() * (std::mem::size_of::<Node>() + 16 * dim + 8 * k)
                > PREFETCH_TREE_BYTES,
            perm: Aligned::from(order),
            xs,
            feats: Aligned::from(feats),
            labels: Aligned::from(labels),
            nodes: Aligned::from(nodes),
            roots,
            bbox: Aligned::from(bbox),
            catsets: Aligned::from(catsets),
        }
    }

    /// Lower bound of d² for every point below `node`.
    #[inline(always)]
    pub fn bound(&self, node: usize, q: &[f64], qf: &[u8], w: &[f64], wf_term: &[f64]) -> f64 {
        let b = &self.bbox[node * 2 * self.dim..(node + 1) * 2 * self.dim];
        let (lo, hi) = b.split_at(self.dim);
        let mut lb = 0.0;
        for j in 0..self.dim {
            // Compare-and-select rather than `f64::max`, whose NaN rules cost extra
            // instructions: coordinates are finite, so both give the same gap.
            let (a, b) = (lo[j] - q[j], q[j] - hi[j]);
            let gap = if a > b { a } else { b };
            let gap = if gap > 0.0 { gap } else { 0.0 };
            lb += w[j] * (gap * gap);
        }
        if self.k > 0 {
            let sets = &self.catsets[node * self.k..(node + 1) * self.k];
            let mut surely = 0usize;
            for kk in 0..self.k {
                if sets[kk] & (1u64 << (qf[kk] & 63)) == 0 {
                    surely += 1;
                }
            }
            lb += wf_term[surely];
        }
        lb
    }
}

/// Trees whose nodes (records, boxes and feature sets) take more bytes than this come mostly
/// from memory, and the search asks for grandchildren ahead. Measured in alternating rounds
/// (`decide_cpu` with a temporary switch, one policy): at 2 000 000 points (about 19 MB of
/// nodes per GG tree) 9 % faster in GG and 9-12 % in LG, at 1 000 000 6 % in GG; at 200 000
/// (1.8 MB per tree) 3 % faster in GG and 2 % slower in LG; at 20 000 and 5 000, whose nodes
/// stay in cache, 4-11 % slower.
const PREFETCH_TREE_BYTES: usize = 8 << 20;

/// The arrays the trees are built into, and the points in tree order.
struct Build<'a> {
    w: &'a [f64],
    k: usize,
    /// Tree position → point id, and the point's continuous part (`w.len()` values),
    /// features (`k`) and label at that position.
    order: Vec<u32>,
    rows: Vec<f64>,
    feats: Vec<u8>,
    labels: Vec<u8>,
    nodes: Vec<Node>,
    bbox: Vec<f64>,
    catsets: Vec<u64>,
    /// Scratch of a split: (coordinate on the axis, id, position) per point of the node, and
    /// one point's row and features while they are moved.
    keys: Vec<(f64, u32, u32)>,
    spare_rows: Vec<f64>,
    spare_feats: Vec<u8>,
}

impl Build<'_> {
    /// Appends the node holding positions `s..e` (bounding box, feature code sets, labels).
    fn push(&mut self, s: usize, e: usize) -> u32 {
        let (dim, k) = (self.w.len(), self.k);
        let me = self.nodes.len();
        let at = self.bbox.len();
        self.bbox.resize(at + dim, f64::INFINITY);
        self.bbox.resize(at + 2 * dim, f64::NEG_INFINITY);
        let (lo, hi) = self.bbox[at..].split_at_mut(dim);
        for x in self.rows[s * dim..e * dim].chunks_exact(dim.max(1)) {
            for (j, &v) in x.iter().enumerate() {
                lo[j] = lo[j].min(v);
                hi[j] = hi[j].max(v);
            }
        }
        let at = self.catsets.len();
        self.catsets.resize(at + k, 0);
        let sets = &mut self.catsets[at..];
        for f in self.feats[s * k..e * k].chunks_exact(k.max(1)) {
            for (set, &c) in sets.iter_mut().zip(f) {
                *set |= 1u64 << (c & 63);
            }
        }
        let labels = self.labels[s..e].iter().fold(0u64, |m, &l| m | (1u64 << l));
        self.nodes.push(Node {
            start: s as u32,
            end: e as u32,
            left: 0,
            right: 0,
            slot: 0,
            grand: 0,
            labels,
            child_labels: [0; 2],
        });
        me as u32
    }

    /// Splits node `me` (holding positions `s..e`) until its leaves hold at most
    /// [`LEAF_SIZE`] points, depth first. The two children of a node are appended
    /// together, so the search, which reads both to compare their bounds, finds them side by
    /// side in memory (one or two cache lines of nodes and of boxes instead of two far-apart
    /// pairs), and the left child's children follow them at once.
    fn split(&mut self, me: u32, s: usize, e: usize) {
        if e - s <= LEAF_SIZE {
            return;
        }
        let (w, dim, k) = (self.w, self.w.len(), self.k);
        let mid = s + (e - s) / 2;
        if dim > 0 {
            let b = &self.bbox[me as usize * 2 * dim..(me as usize + 1) * 2 * dim];
            let (lo, hi) = b.split_at(dim);
            // Split the dimension with the largest weighted extent: that is the one the
            // distance is most sensitive to, so the children's bounds tighten fastest.
            let (axis, _) = (0..dim)
                .map(|j| (j, w[j] * (hi[j] - lo[j]) * (hi[j] - lo[j])))
                .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
            self.keys.clear();
            self.keys
                .extend((s..e).map(|p| (self.rows[p * dim + axis], self.order[p], p as u32)));
            // Ordered by (coordinate, id), as the points are: the same comparisons on the
            // same sequence, so the same partition as selecting on `order` itself.
            self.keys
                .select_nth_unstable_by(mid - s, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for (o, &(_, id, _)) in self.order[s..e].iter_mut().zip(&self.keys) {
                *o = id;
            }
            // Position s + i takes the point at `keys[i].2`: applied in place along the
            // permutation's cycles (a spare copy of the rows would double the build's memory).
            const MOVED: u32 = u32::MAX;
            for i in 0..e - s {
                if self.keys[i].2 == MOVED {
                    continue;
                }
                let first = s + i;
                self.spare_rows.clear();
                self.spare_rows
                    .extend_from_slice(&self.rows[first * dim..(first + 1) * dim]);
                self.spare_feats.clear();
                self.spare_feats
                    .extend_from_slice(&self.feats[first * k..(first + 1) * k]);
                let first_label = self.labels[first];
                let mut to = first;
                loop {
                    let from = self.keys[to - s].2 as usize;
                    self.keys[to - s].2 = MOVED;
                    if from == first {
                        break;
                    }
                    self.rows
                        .copy_within(from * dim..(from + 1) * dim, to * dim);
                    self.feats.copy_within(from * k..(from + 1) * k, to * k);
                    self.labels[to] = self.labels[from];
                    to = from;
                }
                self.rows[to * dim..(to + 1) * dim].copy_from_slice(&self.spare_rows);
                self.feats[to * k..(to + 1) * k].copy_from_slice(&self.spare_feats);
                self.labels[to] = first_label;
            }
        }
        let l = self.push(s, mid);
        let r = self.push(mid, e);
        let child_labels = [self.nodes[l as usize].labels, self.nodes[r as usize].labels];
        let node = &mut self.nodes[me as usize];
        node.left = l;
        node.right = r;
        node.child_labels = child_labels;
        self.split(l, s, mid);
        self.split(r, mid, e);
        self.nodes[me as usize].grand = self.nodes[r as usize].left;
    }
}

/// A candidate: scaled key d̂², unscaled d², point id. Ordered by (key, id).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Entry {
    pub key: f64,
    pub d2: f64,
    /// The squared scale factor g² (key = d² · g²).
    pub g2: f64,
    pub id: u32,
}

#[inline]
pub(crate) fn before(key: f64, id: u32, than: &Entry) -> bool {
    key < than.key || (key == than.key && id < than.id)
}

/// The N best entries per label, kept sorted, in one flat buffer.
#[derive(Debug, Clone)]
pub(crate) struct Tops {
    pub n: usize,
    pub buf: Vec<Entry>,
    pub count: [u8; crate::MAX_LABELS],
}

impl Tops {
    pub fn new(n: usize) -> Self {
        Self {
            n,
            buf: vec![
                Entry {
                    key: f64::INFINITY,
                    d2: f64::INFINITY,
                    g2: 1.0,
                    id: u32::MAX
                };
                n * crate::MAX_LABELS
            ],
            count: [0; crate::MAX_LABELS],
        }
    }

    #[inline]
    pub fn list(&self, label: usize) -> &[Entry] {
        &self.buf[label * self.n..label * self.n + self.count[label] as usize]
    }

    /// Whether (key, id) would enter the list of `label`.
    #[inline(always)]
    pub fn admits(&self, label: usize, key: f64, id: u32) -> bool {
        let c = self.count[label] as usize;
        c < self.n || before(key, id, &self.buf[label * self.n + self.n - 1])
    }

    /// The key a candidate must not exceed to possibly enter `label`'s list.
    #[inline(always)]
    pub fn threshold(&self, label: usize) -> f64 {
        if (self.count[label] as usize) < self.n {
            f64::INFINITY
        } else {
            self.buf[label * self.n + self.n - 1].key
        }
    }

    /// Inserts (the caller checked `admits`). Every point is offered at most once per list
    /// (boosted points are outside the trees, and phase 2 walks one tree once), so no
    /// duplicate check is needed.
    #[inline(always)]
    pub fn insert(&mut self, label: usize, e: Entry) {
        let base = label * self.n;
        let c = self.count[label] as usize;
        let list = &mut self.buf[base..base + self.n];
        debug_assert!(list[..c].iter().all(|x| x.id != e.id));
        let mut i = if c < self.n { c } else { self.n - 1 };
        while i > 0 && before(e.key, e.id, &list[i - 1]) {
            list[i] = list[i - 1];
            i -= 1;
        }
        list[i] = e;
        if c < self.n {
            self.count[label] += 1;
        }
    }

    pub fn clear(&mut self, labels: LabelSet) {
        for l in labels.iter() {
            self.count[l as usize] = 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DataPoint, PointId, Schema};

    /// Every point keeps its own coordinates, features and label through the build's moves;
    /// every node's box is exactly the box of its points and its feature sets and labels are
    /// theirs; every split halves the node at the median of (coordinate, id) on the axis of
    /// the widest weighted extent, with ties on the coordinate (many, here) broken by id.
    #[test]
    fn build_keeps_each_point_with_its_data_and_splits_at_the_median() {
        let mut seed = 9u64;
        let mut next = |m: u64| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) % m
        };
        for schema in [Schema::paper_global(1), Schema::paper_local(1)] {
            let (dim, k) = (schema.dim(), schema.feature_count());
            let mut db = Database::new(schema.clone());
            for _ in 0..3_000 {
                let x: Vec<f64> = (0..dim).map(|_| next(12) as f64 * 0.5).collect();
                let f: Vec<u8> = (0..k).map(|_| next(4) as u8).collect();
                db.push(DataPoint {
                    continuous: &x,
                    features: &f,
                    label: next(5) as u8,
                    outcome: &[0.0],
                })
                .unwrap();
            }
            let w = schema.weights();
            for per_label in [false, true] {
                let ix = Index::build(&db, per_label);
                let mut seen = vec![false; db.len()];
                for &id in ix.perm.iter() {
                    assert!(!std::mem::replace(&mut seen[id as usize], true));
                }
                assert!(seen.iter().all(|&s| s));
                for (p, &id) in ix.perm.iter().enumerate() {
                    assert_eq!(ix.labels[p], db.label(PointId(id)));
                    assert_eq!(&ix.feats[p * k..(p + 1) * k], db.features(PointId(id)));
                }
                for (i, nd) in ix.nodes.iter().enumerate() {
                    let (s, e) = (nd.start as usize, nd.end as usize);
                    let ids = &ix.perm[s..e];
                    let b = &ix.bbox[i * 2 * dim..(i + 1) * 2 * dim];
                    for j in 0..dim {
                        let xs = ids.iter().map(|&id| db.continuous(PointId(id))[j]);
                        assert_eq!(b[j], xs.clone().fold(f64::INFINITY, f64::min));
                        assert_eq!(b[dim + j], xs.fold(f64::NEG_INFINITY, f64::max));
                    }
                    for kk in 0..k {
                        let set = ids
                            .iter()
                            .fold(0u64, |m, &id| m | 1 << db.features(PointId(id))[kk]);
                        assert_eq!(ix.catsets[i * k + kk], set);
                    }
                    let labels = ids
                        .iter()
                        .fold(0u64, |m, &id| m | 1 << db.label(PointId(id)));
                    assert_eq!(nd.labels, labels);
                    if nd.left == 0 {
                        assert!(e - s <= LEAF_SIZE);
                        let base = nd.slot as usize * dim * LEAF_SIZE;
                        for (off, &id) in ids.iter().enumerate() {
                            for j in 0..dim {
                                assert_eq!(
                                    ix.xs[base + j * LEAF_SIZE + off],
                                    db.continuous(PointId(id))[j]
                                );
                            }
                        }
                        continue;
                    }
                    let (l, r) = (&ix.nodes[nd.left as usize], &ix.nodes[nd.right as usize]);
                    let mid = s + (e - s) / 2;
                    assert_eq!(
                        (l.start, l.end, r.start, r.end),
                        (nd.start, mid as u32, mid as u32, nd.end)
                    );
                    let (lo, hi) = b.split_at(dim);
                    let axis = (0..dim)
                        .map(|j| (j, w[j] * (hi[j] - lo[j]) * (hi[j] - lo[j])))
                        .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a })
                        .0;
                    let key = |id: u32| (db.continuous(PointId(id))[axis], id);
                    let left_max = ix.perm[s..mid]
                        .iter()
                        .map(|&id| key(id))
                        .fold((f64::NEG_INFINITY, 0), |a, b| if b > a { b } else { a });
                    for &id in &ix.perm[mid..e] {
                        assert!(
                            key(id) > left_max,
                            "node {i}: {:?} vs {left_max:?}",
                            key(id)
                        );
                    }
                }
            }
        }
    }
}
