//! The exact search index: a k-d tree over every point's continuous part, stored as a wide
//! tree (eight children a node, three binary levels in one) with the leaves in a blocked
//! structure-of-arrays layout, whose pruning bounds stay valid under the Q scale factors and
//! the masks.
//!
//! Why wide: at 2 000 000 points a binary tree is 16 levels deep and the walk waits on memory
//! at about every level it goes down. A wide node keeps the boxes, labels and references of
//! the eight binary nodes three levels below it side by side (lane c of each array), so one
//! trip brings what three binary levels took, and their eight bounds are one vector pass. The
//! boxes are stored in f32 rounded outward (the lower corner down, the upper up), which only
//! widens them, so the bounds stay valid and a node is half the lines.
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

/// Children per wide node: three binary levels in one.
pub(crate) const FANOUT: usize = 8;

/// Binary levels per wide level.
const LEVELS: u32 = FANOUT.trailing_zeros();

/// A child reference with this bit set names a leaf (by its slot); without it, a wide node.
pub(crate) const LEAF: u32 = 1 << 31;

/// A node of the binary k-d tree the wide tree is made from.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Node {
    pub start: u32,
    pub end: u32,
    /// Children, or 0 for a leaf (node 0 is the first tree's root and never a child).
    pub left: u32,
    pub right: u32,
    /// For a leaf: its slot in the padded coordinate blocks (leaves in position order).
    pub slot: u32,
    /// The labels of the points below the node (bit l for label l).
    pub labels: u64,
}

/// A leaf: positions `start..end` (at most [`LEAF_SIZE`]), and the labels among them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Leaf {
    pub start: u32,
    pub end: u32,
    pub labels: u64,
}

/// The binary k-d tree: nodes with exact boxes and feature sets, the points in tree order.
#[derive(Debug)]
pub(crate) struct BinaryTree {
    pub dim: usize,
    pub k: usize,
    /// Tree position → point id, and the point's continuous part, features and label there.
    pub order: Vec<u32>,
    pub rows: Vec<f64>,
    pub feats: Vec<u8>,
    pub labels: Vec<u8>,
    pub nodes: Vec<Node>,
    /// Per node: lower corner then upper corner (2 · dim values).
    pub bbox: Vec<f64>,
    /// Per node and feature: bitset of (code mod 64) of the codes present below the node.
    pub catsets: Vec<u64>,
    /// Per label, its tree's root node ([`NO_ROOT`] for none); with one tree for every label,
    /// `roots[0]` is its root.
    pub roots: [u32; MAX_LABELS],
}

/// The wide tree and the points reordered into tree order.
#[derive(Debug, Clone)]
pub(crate) struct Index {
    pub dim: usize,
    pub k: usize,
    /// Whether the search asks for the next wide node's lines ahead, and a state change for
    /// the lines it will touch: only a tree too large for the caches gains from either; in a
    /// smaller one the requests only cost.
    pub prefetch_ahead: bool,
    /// Tree position → point id.
    pub perm: Aligned<u32>,
    /// Continuous parts, blocked per leaf and padded: the leaf in slot `b` stores dimension j
    /// of its points at `(b * dim + j) * LEAF_SIZE ..`, so a leaf is one contiguous block and
    /// every column has the same fixed length, which lets the scan run as whole vectors.
    /// Padding lanes hold 0 and are never read as points.
    pub xs: Aligned<f64>,
    /// Features and labels, blocked per leaf like `xs` (the point at offset `o` of the leaf
    /// in slot `b` at `b * LEAF_SIZE + o`, its features from `(b * LEAF_SIZE + o) * k`): as
    /// with the coordinates, the search finds a leaf's lines from its slot alone, and asks
    /// for them before it reads the leaf's record.
    pub feats: Aligned<u8>,
    pub labels: Aligned<u8>,
    /// The leaves by slot.
    pub leaves: Aligned<Leaf>,
    /// Wide node `w`'s children, lane `c`: box corners (f32, rounded outward) at
    /// `(w * dim + j) * FANOUT + c`, labels and reference at `w * FANOUT + c`, feature code
    /// sets at `(w * k + f) * FANOUT + c`. An unused lane holds no label.
    pub lo: Aligned<f32>,
    pub hi: Aligned<f32>,
    pub child_labels: Aligned<u64>,
    pub child_cats: Aligned<u64>,
    pub children: Aligned<u32>,
    /// Per label, the reference of its tree's root ([`NO_ROOT`] for none); with one tree for
    /// every label, `roots[0]` is its root.
    pub roots: [u32; MAX_LABELS],
}

impl BinaryTree {
    /// One tree over every point (`per_label` false), or one tree per label (`per_label`
    /// true, the trees' points grouped by label, [`BinaryTree::roots`] naming each root).
    pub fn build(db: &Database, per_label: bool) -> Self {
        let dim = db.schema().dim();
        let k = db.schema().feature_count();
        let n = db.len();
        let weights = db.schema().weights().to_vec();
        let mut order: Vec<u32> = (0..n as u32).collect();
        if per_label {
            order.sort_by_key(|&id| (db.label(crate::PointId(id)), id));
        }
        // The points' coordinates, features and labels in tree order, moved with `order` at
        // every split: the build then reads them front to back, where looking each point up
        // in the database took a trip to memory per point, level and comparison.
        let tree = Self {
            dim,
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
            roots: [NO_ROOT; MAX_LABELS],
        };
        let mut b = Build {
            w: &weights,
            t: tree,
            keys: Vec::new(),
            spare_rows: Vec::new(),
            spare_feats: Vec::new(),
        };
        let mut start = 0;
        while start < n {
            let label = b.t.labels[start];
            let mut end = start + 1;
            while end < n && (!per_label || b.t.labels[end] == label) {
                end += 1;
            }
            let root = b.push(start, end);
            b.split(root, start, end);
            b.t.roots[if per_label { label as usize } else { 0 }] = root;
            start = end;
        }
        let mut tree = b.t;
        // Depth first, so the slots follow the positions.
        for (slot, node) in tree.nodes.iter_mut().filter(|nd| nd.left == 0).enumerate() {
            node.slot = slot as u32;
        }
        tree
    }

    /// Binary levels from `node` down to its deepest leaf.
    fn height(&self, node: u32) -> u32 {
        let nd = &self.nodes[node as usize];
        if nd.left == 0 {
            0
        } else {
            1 + self.height(nd.left).max(self.height(nd.right))
        }
    }

    /// The nodes `levels` binary levels below `node` (a leaf above that depth stands for
    /// itself), left to right.
    fn frontier(&self, node: u32, levels: u32, out: &mut Vec<u32>) {
        let nd = &self.nodes[node as usize];
        if levels == 0 || nd.left == 0 {
            out.push(node);
        } else {
            self.frontier(nd.left, levels - 1, out);
            self.frontier(nd.right, levels - 1, out);
        }
    }
}

impl Index {
    /// One tree over every point (`per_label` false), or one tree per label (`per_label`
    /// true, [`Index::roots`] naming each root).
    pub fn build(db: &Database, per_label: bool) -> Self {
        Self::from_binary(BinaryTree::build(db, per_label))
    }

    /// The wide tree of `bin`: each wide node holds the binary nodes three levels below it
    /// as its children. The root takes the levels left over (the height modulo three), so
    /// the bottom wide nodes are the full ones: they are by far the most.
    pub fn from_binary(bin: BinaryTree) -> Self {
        let (dim, k) = (bin.dim, bin.k);
        let mut wide = Wide::default();
        let mut roots = [NO_ROOT; MAX_LABELS];
        for (r, &b) in roots.iter_mut().zip(&bin.roots) {
            if b != NO_ROOT {
                let top = match bin.height(b) % LEVELS {
                    0 => LEVELS,
                    h => h,
                };
                *r = wide.add(&bin, b, top);
            }
        }
        let leaves: Vec<Leaf> = bin
            .nodes
            .iter()
            .filter(|nd| nd.left == 0)
            .map(|nd| Leaf {
                start: nd.start,
                end: nd.end,
                labels: nd.labels,
            })
            .collect();
        let BinaryTree {
            order,
            rows,
            feats,
            labels,
            nodes,
            bbox,
            catsets,
            ..
        } = bin;
        // Freed before the leaf blocks are allocated, and the rows once they are filled in:
        // the build never holds more than the rows beside one copy of the blocks.
        drop((nodes, bbox, catsets));
        let mut xs = Aligned::filled(0.0, leaves.len() * dim * LEAF_SIZE);
        for (slot, leaf) in leaves.iter().enumerate() {
            let (s, e) = (leaf.start as usize, leaf.end as usize);
            let base = slot * dim * LEAF_SIZE;
            for (off, x) in rows[s * dim..e * dim].chunks_exact(dim.max(1)).enumerate() {
                for (j, &v) in x.iter().enumerate() {
                    xs[base + j * LEAF_SIZE + off] = v;
                }
            }
        }
        drop(rows);
        let mut slot_feats = Aligned::filled(0u8, leaves.len() * LEAF_SIZE * k);
        let mut slot_labels = Aligned::filled(0u8, leaves.len() * LEAF_SIZE);
        for (slot, leaf) in leaves.iter().enumerate() {
            let (s, e) = (leaf.start as usize, leaf.end as usize);
            let at = slot * LEAF_SIZE;
            slot_labels[at..at + e - s].copy_from_slice(&labels[s..e]);
            slot_feats[at * k..(at + e - s) * k].copy_from_slice(&feats[s * k..e * k]);
        }
        drop((feats, labels));
        let wide_bytes = wide.children.len() * (4 + 8 + 8 * dim + 8 * k);
        Self {
            dim,
            k,
            prefetch_ahead: wide_bytes > PREFETCH_TREE_BYTES,
            perm: Aligned::from(order),
            xs,
            feats: slot_feats,
            labels: slot_labels,
            leaves: Aligned::from(leaves),
            lo: Aligned::from(wide.lo),
            hi: Aligned::from(wide.hi),
            child_labels: Aligned::from(wide.labels),
            child_cats: Aligned::from(wide.cats),
            children: Aligned::from(wide.children),
            roots,
        }
    }

    /// Lower bounds of d² for every point below each child of wide node `w` (lanes without
    /// a child hold no label; their bound means nothing).
    #[inline(always)]
    pub fn child_bounds(
        &self,
        w: usize,
        q: &[f64],
        qf: &[u8],
        wt: &[f64],
        wf_term: &[f64],
    ) -> [f64; FANOUT] {
        let mut lb = [0.0; FANOUT];
        let span = self.dim * FANOUT;
        let (lo, hi) = (
            &self.lo[w * span..(w + 1) * span],
            &self.hi[w * span..(w + 1) * span],
        );
        for j in 0..self.dim {
            let (qj, wj) = (q[j], wt[j]);
            let (lo, hi) = (&lo[j * FANOUT..][..FANOUT], &hi[j * FANOUT..][..FANOUT]);
            for c in 0..FANOUT {
                // Compare-and-select rather than `f64::max`, whose NaN rules cost extra
                // instructions: neither side is NaN (the query is finite, and a corner beyond
                // f32's range is -inf or +inf, whose side is -inf), so both give the same gap.
                // The same operations in the same order as a key's d², on a box that holds
                // the point, so rounding keeps every term, and the sum, at most the key's.
                let (a, b) = (lo[c] as f64 - qj, qj - hi[c] as f64);
                let gap = if a > b { a } else { b };
                let gap = if gap > 0.0 { gap } else { 0.0 };
                lb[c] += wj * (gap * gap);
            }
        }
        if self.k > 0 {
            let sets = &self.child_cats[w * self.k * FANOUT..(w + 1) * self.k * FANOUT];
            let mut surely = [0usize; FANOUT];
            for (kk, &f) in qf.iter().enumerate().take(self.k) {
                let bit = 1u64 << (f & 63);
                for c in 0..FANOUT {
                    surely[c] += (sets[kk * FANOUT + c] & bit == 0) as usize;
                }
            }
            for c in 0..FANOUT {
                lb[c] += wf_term[surely[c]];
            }
        }
        lb
    }
}

/// The largest f32 at most `x` (a box's lower corner, rounded outward).
fn f32_at_most(x: f64) -> f32 {
    let f = x as f32;
    if f as f64 > x { f.next_down() } else { f }
}

/// The smallest f32 at least `x` (a box's upper corner, rounded outward).
fn f32_at_least(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) < x { f.next_up() } else { f }
}

/// The wide nodes' arrays while they are built.
#[derive(Default)]
struct Wide {
    lo: Vec<f32>,
    hi: Vec<f32>,
    labels: Vec<u64>,
    cats: Vec<u64>,
    children: Vec<u32>,
}

impl Wide {
    /// Adds the wide subtree of binary node `node`, whose children are `levels` binary levels
    /// down (those of its children three), parents before children; returns its reference.
    fn add(&mut self, bin: &BinaryTree, node: u32, levels: u32) -> u32 {
        let nd = &bin.nodes[node as usize];
        if nd.left == 0 {
            return LEAF | nd.slot;
        }
        let (dim, k) = (bin.dim, bin.k);
        let w = self.children.len() / FANOUT;
        self.lo.resize((w + 1) * dim * FANOUT, 0.0);
        self.hi.resize((w + 1) * dim * FANOUT, 0.0);
        self.labels.resize((w + 1) * FANOUT, 0);
        self.cats.resize((w + 1) * k * FANOUT, 0);
        self.children.resize((w + 1) * FANOUT, NO_ROOT);
        let mut front = Vec::with_capacity(FANOUT);
        bin.frontier(node, levels, &mut front);
        for (c, &x) in front.iter().enumerate() {
            let x = x as usize;
            let b = &bin.bbox[x * 2 * dim..(x + 1) * 2 * dim];
            for j in 0..dim {
                self.lo[(w * dim + j) * FANOUT + c] = f32_at_most(b[j]);
                self.hi[(w * dim + j) * FANOUT + c] = f32_at_least(b[dim + j]);
            }
            for kk in 0..k {
                self.cats[(w * k + kk) * FANOUT + c] = bin.catsets[x * k + kk];
            }
            self.labels[w * FANOUT + c] = bin.nodes[x].labels;
        }
        for (c, &x) in front.iter().enumerate() {
            let r = self.add(bin, x, LEVELS);
            self.children[w * FANOUT + c] = r;
        }
        w as u32
    }
}

/// Trees whose wide nodes take more bytes than this come mostly from beyond the L1 and L2
/// caches, and the search asks for the next one's lines ahead (a state change for its lines
/// too). Measured with `decide_cpu` (thresholds alternated between binaries, three rounds):
/// at 200 000 points (560 kB of wide nodes per GG tree) 13.3-14.1 against 14.9-15.1 µs GG
/// and 13.3-13.5 against 14.5-15.1 µs LG; at 2 000 000 GG 24.6-26.3 against 25.9-26.6 µs,
/// LG 20.9-23.2 against 23.4-25.2 µs; LG at 20 000 (71 kB) 5.76-5.92 against 6.04-6.15 µs.
/// Asking in every tree made 3 000 and 5 000 points 15-20 % slower.
const PREFETCH_TREE_BYTES: usize = 64 << 10;

/// A binary tree while it is built, and the scratch of its splits.
struct Build<'a> {
    w: &'a [f64],
    t: BinaryTree,
    /// Scratch of a split: (coordinate on the axis, id, position) per point of the node, and
    /// one point's row and features while they are moved.
    keys: Vec<(f64, u32, u32)>,
    spare_rows: Vec<f64>,
    spare_feats: Vec<u8>,
}

impl Build<'_> {
    /// Appends the node holding positions `s..e` (bounding box, feature code sets, labels).
    fn push(&mut self, s: usize, e: usize) -> u32 {
        let (dim, k) = (self.w.len(), self.t.k);
        let me = self.t.nodes.len();
        let at = self.t.bbox.len();
        self.t.bbox.resize(at + dim, f64::INFINITY);
        self.t.bbox.resize(at + 2 * dim, f64::NEG_INFINITY);
        let (lo, hi) = self.t.bbox[at..].split_at_mut(dim);
        for x in self.t.rows[s * dim..e * dim].chunks_exact(dim.max(1)) {
            for (j, &v) in x.iter().enumerate() {
                lo[j] = lo[j].min(v);
                hi[j] = hi[j].max(v);
            }
        }
        let at = self.t.catsets.len();
        self.t.catsets.resize(at + k, 0);
        let sets = &mut self.t.catsets[at..];
        for f in self.t.feats[s * k..e * k].chunks_exact(k.max(1)) {
            for (set, &c) in sets.iter_mut().zip(f) {
                *set |= 1u64 << (c & 63);
            }
        }
        let labels = self.t.labels[s..e]
            .iter()
            .fold(0u64, |m, &l| m | (1u64 << l));
        self.t.nodes.push(Node {
            start: s as u32,
            end: e as u32,
            left: 0,
            right: 0,
            slot: 0,
            labels,
        });
        me as u32
    }

    /// Splits node `me` (holding positions `s..e`) until its leaves hold at most
    /// [`LEAF_SIZE`] points, depth first (so the leaves, numbered in node order, follow the
    /// positions).
    fn split(&mut self, me: u32, s: usize, e: usize) {
        if e - s <= LEAF_SIZE {
            return;
        }
        let (w, dim, k) = (self.w, self.w.len(), self.t.k);
        let mid = s + (e - s) / 2;
        if dim > 0 {
            let b = &self.t.bbox[me as usize * 2 * dim..(me as usize + 1) * 2 * dim];
            let (lo, hi) = b.split_at(dim);
            // Split the dimension with the largest weighted extent: that is the one the
            // distance is most sensitive to, so the children's bounds tighten fastest.
            let (axis, _) = (0..dim)
                .map(|j| (j, w[j] * (hi[j] - lo[j]) * (hi[j] - lo[j])))
                .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
            self.keys.clear();
            self.keys
                .extend((s..e).map(|p| (self.t.rows[p * dim + axis], self.t.order[p], p as u32)));
            // Ordered by (coordinate, id), as the points are: the same comparisons on the
            // same sequence, so the same partition as selecting on `order` itself.
            self.keys
                .select_nth_unstable_by(mid - s, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for (o, &(_, id, _)) in self.t.order[s..e].iter_mut().zip(&self.keys) {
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
                    .extend_from_slice(&self.t.rows[first * dim..(first + 1) * dim]);
                self.spare_feats.clear();
                self.spare_feats
                    .extend_from_slice(&self.t.feats[first * k..(first + 1) * k]);
                let first_label = self.t.labels[first];
                let mut to = first;
                loop {
                    let from = self.keys[to - s].2 as usize;
                    self.keys[to - s].2 = MOVED;
                    if from == first {
                        break;
                    }
                    self.t
                        .rows
                        .copy_within(from * dim..(from + 1) * dim, to * dim);
                    self.t.feats.copy_within(from * k..(from + 1) * k, to * k);
                    self.t.labels[to] = self.t.labels[from];
                    to = from;
                }
                self.t.rows[to * dim..(to + 1) * dim].copy_from_slice(&self.spare_rows);
                self.t.feats[to * k..(to + 1) * k].copy_from_slice(&self.spare_feats);
                self.t.labels[to] = first_label;
            }
        }
        let l = self.push(s, mid);
        let r = self.push(mid, e);
        let node = &mut self.t.nodes[me as usize];
        node.left = l;
        node.right = r;
        self.split(l, s, mid);
        self.split(r, mid, e);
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
        let mut next = crate::testutil::lcg(9);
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
                let ix = BinaryTree::build(&db, per_label);
                let mut seen = vec![false; db.len()];
                for &id in ix.order.iter() {
                    assert!(!std::mem::replace(&mut seen[id as usize], true));
                }
                assert!(seen.iter().all(|&s| s));
                for (p, &id) in ix.order.iter().enumerate() {
                    assert_eq!(ix.labels[p], db.label(PointId(id)));
                    assert_eq!(&ix.feats[p * k..(p + 1) * k], db.features(PointId(id)));
                    assert_eq!(&ix.rows[p * dim..(p + 1) * dim], db.continuous(PointId(id)));
                }
                for (i, nd) in ix.nodes.iter().enumerate() {
                    let (s, e) = (nd.start as usize, nd.end as usize);
                    let ids = &ix.order[s..e];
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
                    let left_max = ix.order[s..mid]
                        .iter()
                        .map(|&id| key(id))
                        .fold((f64::NEG_INFINITY, 0), |a, b| if b > a { b } else { a });
                    for &id in &ix.order[mid..e] {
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

    /// The wide tree holds the binary tree's nodes three levels apart (the root fewer): each
    /// wide node's lanes are its children's boxes, rounded outward to f32 (so every point
    /// of a child lies inside, and the corners are within one f32 step of the exact ones),
    /// their feature code sets and labels; the children's position ranges tile the parent's
    /// in order; the leaves tile every tree, their blocks hold their points' coordinates,
    /// and below the root every path from a wide node to a leaf crosses full levels.
    #[test]
    fn wide_nodes_hold_their_childrens_boxes_and_the_leaves_tile_the_tree() {
        let mut seed = 5u64;
        let mut next = |m: u64| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) % m
        };
        for (schema, n) in [
            (Schema::paper_global(1), 20_000),
            (Schema::paper_local(1), 7_000),
            (Schema::paper_global(1), 20),
        ] {
            let (dim, k) = (schema.dim(), schema.feature_count());
            let mut db = Database::new(schema);
            for _ in 0..n {
                // Values with more bits than an f32 holds, so the rounding shows.
                let x: Vec<f64> = (0..dim)
                    .map(|_| next(1 << 40) as f64 / (1u64 << 30) as f64 - 512.0)
                    .collect();
                let f: Vec<u8> = (0..k).map(|_| next(4) as u8).collect();
                db.push(DataPoint {
                    continuous: &x,
                    features: &f,
                    label: next(5) as u8,
                    outcome: &[0.0],
                })
                .unwrap();
            }
            for per_label in [false, true] {
                let ix = Index::build(&db, per_label);
                let point = |p: usize| db.continuous(PointId(ix.perm[p]));
                // Walks the subtree of `r` (checking each lane with `check`); returns its
                // position range and labels.
                fn walk(
                    ix: &Index,
                    r: u32,
                    depth: usize,
                    leaf_depths: &mut Vec<usize>,
                    check: &dyn Fn(u32, usize, usize, usize),
                ) -> (usize, usize, u64) {
                    if r & LEAF != 0 {
                        let leaf = &ix.leaves[(r & !LEAF) as usize];
                        leaf_depths.push(depth);
                        return (leaf.start as usize, leaf.end as usize, leaf.labels);
                    }
                    let w = r as usize;
                    let (mut start, mut end, mut labels) = (usize::MAX, 0, 0);
                    for c in 0..FANOUT {
                        let child = ix.children[w * FANOUT + c];
                        if child == NO_ROOT {
                            assert_eq!(ix.child_labels[w * FANOUT + c], 0);
                            continue;
                        }
                        let (s, e, l) = walk(ix, child, depth + 1, leaf_depths, check);
                        assert!(start == usize::MAX || s == end, "lanes out of order");
                        start = start.min(s);
                        end = e;
                        labels |= l;
                        assert_eq!(ix.child_labels[w * FANOUT + c], l);
                        check(r, c, s, e);
                    }
                    (start, end, labels)
                }
                let check = |r: u32, c: usize, s: usize, e: usize| {
                    let w = r as usize;
                    for j in 0..dim {
                        let lo = ix.lo[(w * dim + j) * FANOUT + c];
                        let hi = ix.hi[(w * dim + j) * FANOUT + c];
                        let xs = (s..e).map(|p| point(p)[j]);
                        let (min, max) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |a, x| {
                            (a.0.min(x), a.1.max(x))
                        });
                        assert!((lo as f64) <= min && (lo.next_up() as f64) > min);
                        assert!((hi as f64) >= max && (hi.next_down() as f64) < max);
                    }
                    for kk in 0..k {
                        let set =
                            (s..e).fold(0u64, |m, p| m | 1 << db.features(PointId(ix.perm[p]))[kk]);
                        assert_eq!(ix.child_cats[(w * k + kk) * FANOUT + c], set);
                    }
                };
                let mut covered = 0;
                for &root in ix.roots.iter().filter(|&&r| r != NO_ROOT) {
                    let mut depths = Vec::new();
                    let (s, e, _) = walk(&ix, root, 0, &mut depths, &check);
                    assert_eq!(s, covered);
                    covered = e;
                    // Leaves differ in binary depth by at most one, so in wide depth too, and
                    // the root's own lanes may be fewer but no wide level below is skipped.
                    let (lo, hi) = (depths.iter().min(), depths.iter().max());
                    assert!(hi.unwrap() - lo.unwrap() <= 1, "{depths:?}");
                }
                assert_eq!(covered, db.len());
                // The root takes the leftover levels, so the many bottom nodes are full.
                let used = ix.child_labels.iter().filter(|&&l| l != 0).count();
                if n > 1000 {
                    assert!(
                        used * 10 > ix.children.len() * 9,
                        "{used} of {}",
                        ix.children.len()
                    );
                }
                for (slot, leaf) in ix.leaves.iter().enumerate() {
                    assert!(leaf.end as usize - leaf.start as usize <= LEAF_SIZE);
                    for p in leaf.start as usize..leaf.end as usize {
                        let off = p - leaf.start as usize;
                        for j in 0..dim {
                            let at = (slot * dim + j) * LEAF_SIZE + off;
                            assert_eq!(ix.xs[at], point(p)[j]);
                        }
                        let id = PointId(ix.perm[p]);
                        let at = slot * LEAF_SIZE + off;
                        assert_eq!(ix.labels[at], db.label(id));
                        assert_eq!(&ix.feats[at * k..(at + 1) * k], db.features(id));
                    }
                }
            }
        }
    }
}
