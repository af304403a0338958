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
    /// Whether the search asks for grandchildren ahead (see [`Node::grand`]): only a tree
    /// too large for the caches gains from it; in a smaller one the requests only cost.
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
        let mut nodes = Vec::new();
        let mut bbox = Vec::new();
        let mut catsets = Vec::new();
        let mut roots = [NO_ROOT; MAX_LABELS];
        if per_label {
            order.sort_by_key(|&id| (db.label(crate::PointId(id)), id));
        }
        let mut start = 0;
        while start < n {
            let label = db.label(crate::PointId(order[start]));
            let mut end = start + 1;
            while end < n && (!per_label || db.label(crate::PointId(order[end])) == label) {
                end += 1;
            }
            roots[label as usize] = build_node(
                db,
                &weights,
                &mut order[start..end],
                start,
                &mut nodes,
                &mut bbox,
                &mut catsets,
            );
            start = end;
        }
        let mut slot = 0usize;
        for node in nodes.iter_mut().filter(|nd| nd.left == 0) {
            node.slot = slot as u32;
            slot += 1;
        }
        let mut xs = vec![0.0; slot * dim * LEAF_SIZE];
        for node in nodes.iter().filter(|nd| nd.left == 0) {
            let (s, e) = (node.start as usize, node.end as usize);
            let base = node.slot as usize * dim * LEAF_SIZE;
            for (off, p) in (s..e).enumerate() {
                let x = db.continuous(crate::PointId(order[p]));
                for j in 0..dim {
                    xs[base + j * LEAF_SIZE + off] = x[j];
                }
            }
        }
        let mut feats = Vec::with_capacity(n * k);
        let mut labels = Vec::with_capacity(n);
        for &id in &order {
            feats.extend_from_slice(db.features(crate::PointId(id)));
            labels.push(db.label(crate::PointId(id)));
        }
        Self {
            dim,
            k,
            prefetch_grandchildren: nodes.len() * (std::mem::size_of::<Node>() + 16 * dim + 8 * k)
                > PREFETCH_TREE_BYTES,
            perm: Aligned::from(order),
            xs: Aligned::from(xs),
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

/// The arrays a tree is built into.
struct Build<'a> {
    db: &'a Database,
    w: &'a [f64],
    nodes: &'a mut Vec<Node>,
    bbox: &'a mut Vec<f64>,
    catsets: &'a mut Vec<u64>,
}

/// Builds the tree over `order` (positions from `start`) and returns its root.
fn build_node(
    db: &Database,
    w: &[f64],
    order: &mut [u32],
    start: usize,
    nodes: &mut Vec<Node>,
    bbox: &mut Vec<f64>,
    catsets: &mut Vec<u64>,
) -> u32 {
    let mut b = Build {
        db,
        w,
        nodes,
        bbox,
        catsets,
    };
    let root = b.push(order, start);
    b.split(root, order, start);
    root
}

impl Build<'_> {
    /// Appends the node holding `order` (bounding box, feature code sets, labels).
    fn push(&mut self, order: &[u32], start: usize) -> u32 {
        let (db, dim) = (self.db, self.w.len());
        let k = db.schema().feature_count();
        let me = self.nodes.len();
        let mut lo = vec![f64::INFINITY; dim];
        let mut hi = vec![f64::NEG_INFINITY; dim];
        let mut sets = vec![0u64; k];
        let mut labels = 0u64;
        for &id in order.iter() {
            let p = crate::PointId(id);
            labels |= 1u64 << db.label(p);
            let x = db.continuous(p);
            for j in 0..dim {
                lo[j] = lo[j].min(x[j]);
                hi[j] = hi[j].max(x[j]);
            }
            for (s, &c) in sets.iter_mut().zip(db.features(p)) {
                *s |= 1u64 << (c & 63);
            }
        }
        self.nodes.push(Node {
            start: start as u32,
            end: (start + order.len()) as u32,
            left: 0,
            right: 0,
            slot: 0,
            grand: 0,
            labels,
            child_labels: [0; 2],
        });
        self.bbox.extend_from_slice(&lo);
        self.bbox.extend_from_slice(&hi);
        self.catsets.extend_from_slice(&sets);
        me as u32
    }

    /// Splits node `me` (holding `order`, positions from `start`) until its leaves hold at
    /// most [`LEAF_SIZE`] points, depth first. The two children of a node are appended
    /// together, so the search, which reads both to compare their bounds, finds them side by
    /// side in memory (one or two cache lines of nodes and of boxes instead of two far-apart
    /// pairs), and the left child's children follow them at once.
    fn split(&mut self, me: u32, order: &mut [u32], start: usize) {
        if order.len() <= LEAF_SIZE {
            return;
        }
        let (db, w, dim) = (self.db, self.w, self.w.len());
        let mid = order.len() / 2;
        if dim > 0 {
            let b = &self.bbox[me as usize * 2 * dim..(me as usize + 1) * 2 * dim];
            let (lo, hi) = b.split_at(dim);
            // Split the dimension with the largest weighted extent: that is the one the
            // distance is most sensitive to, so the children's bounds tighten fastest.
            let (axis, _) = (0..dim)
                .map(|j| (j, w[j] * (hi[j] - lo[j]) * (hi[j] - lo[j])))
                .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
            order.select_nth_unstable_by(mid, |&a, &b| {
                let xa = db.continuous(crate::PointId(a))[axis];
                let xb = db.continuous(crate::PointId(b))[axis];
                xa.total_cmp(&xb).then(a.cmp(&b))
            });
        }
        let (left, right) = order.split_at_mut(mid);
        let l = self.push(left, start);
        let r = self.push(right, start + mid);
        let child_labels = [self.nodes[l as usize].labels, self.nodes[r as usize].labels];
        let node = &mut self.nodes[me as usize];
        node.left = l;
        node.right = r;
        node.child_labels = child_labels;
        self.split(l, left, start);
        self.split(r, right, start + mid);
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
