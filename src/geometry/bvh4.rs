//! A 4-wide BVH with SIMD slab tests, collapsed from the binary BVH that obvhs builds (PLOC,
//! Meister and Bittner 2018, plus parallel reinsertion). Each node stores its four children's
//! boxes in structure-of-arrays form so one ray tests all four with 4-wide (SSE) arithmetic,
//! in the manner of Embree's BVH4 (Wald et al. 2014). Collapse: a BVH2 node's children are
//! expanded, largest surface area first, until four remain or only leaves are left.
//!
//! Robustness: the slab test is made conservative by widening the exit distance by 1 + 2γ₃
//! (pbrt-v3 §3.9.2); NaN from 0·∞ (a ray lying in a slab plane) is ordered away so it never
//! culls; leaf boxes are padded by the caller. Closest-hit traversal visits children near to
//! far (the nearest hit child is visited next without a trip through the stack); any-hit
//! traversal pushes them unsorted.

use glam::{Vec3, Vec4};
use obvhs::bvh2::Bvh2;
use std::mem::MaybeUninit;

/// Traversal stack entries kept on the machine stack (at most 3 pushes per level, so trees up to
/// ~85 levels deep); deeper traversals spill to a heap vector rather than drop nodes.
const STACK: usize = 256;

/// Sentinel `count` of an empty child slot.
const EMPTY: u32 = u32::MAX;

/// One node: four child boxes (SoA) and, per child, either an inner node index (`count == 0`)
/// or a leaf's primitive range `[first, first + count)`.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct Node4 {
    min_x: Vec4,
    min_y: Vec4,
    min_z: Vec4,
    max_x: Vec4,
    max_y: Vec4,
    max_z: Vec4,
    first: [u32; 4],
    count: [u32; 4],
}

impl Node4 {
    fn empty() -> Node4 {
        let inf = Vec4::splat(f32::INFINITY);
        Node4 {
            min_x: inf,
            min_y: inf,
            min_z: inf,
            max_x: -inf,
            max_y: -inf,
            max_z: -inf,
            first: [0; 4],
            count: [EMPTY; 4],
        }
    }
}

/// The 4-wide tree. Primitive ranges index the BVH2's `primitive_indices` order, which the
/// caller uses to lay out its primitive records.
#[derive(Clone, Debug, Default)]
pub struct Bvh4 {
    pub nodes: Vec<Node4>,
    /// If the whole tree is one leaf (tiny scenes), its range; `nodes` is then empty.
    pub root_leaf: Option<(u32, u32)>,
    /// Levels of inner nodes (0 without `nodes`). Traversal keeps at most 3·depth + 1 entries
    /// pending, so trees with 3·depth + 1 ≤ `STACK` (all but pathological ones) are traversed
    /// without the spill checks.
    pub depth: u32,
}

/// A ray prepared for slab tests.
#[derive(Clone, Copy, Debug)]
pub struct SlabRay {
    ox: Vec4,
    oy: Vec4,
    oz: Vec4,
    idx: Vec4,
    idy: Vec4,
    idz: Vec4,
}

impl SlabRay {
    #[inline]
    pub fn new(o: Vec3, d: Vec3) -> SlabRay {
        Self::with_inverse(o, Self::inverse(d))
    }

    /// 1/d per component, in one 4-wide division (the same bits as three scalar ones).
    #[inline(always)]
    pub fn inverse(d: Vec3) -> Vec3 {
        let inv = Vec4::ONE / Vec4::new(d.x, d.y, d.z, 1.0);
        Vec3::new(inv.x, inv.y, inv.z)
    }

    /// A slab ray from origin `o` and reciprocal direction `inv` (see [`inverse`](Self::inverse)).
    #[inline(always)]
    pub fn with_inverse(o: Vec3, inv: Vec3) -> SlabRay {
        SlabRay {
            ox: Vec4::splat(o.x),
            oy: Vec4::splat(o.y),
            oz: Vec4::splat(o.z),
            idx: Vec4::splat(inv.x),
            idy: Vec4::splat(inv.y),
            idz: Vec4::splat(inv.z),
        }
    }
}

/// Bit `i` set: slot `i` of a node holds a child (`count[i] != EMPTY`). One 4-wide compare on
/// x86-64 (SSE2, baseline): the four scalar compares, shifts and ors were ≈ 18 instructions per
/// node visit; the mask is the same (tested against [`filled_slots_scalar`]).
#[inline(always)]
fn filled_slots(count: &[u32; 4]) -> u32 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of the x86-64 baseline; the unaligned load reads exactly the
        // 16 bytes of `count`.
        unsafe {
            let c = _mm_loadu_si128(count.as_ptr().cast::<__m128i>());
            let empty = _mm_cmpeq_epi32(c, _mm_set1_epi32(EMPTY as i32));
            !(_mm_movemask_ps(_mm_castsi128_ps(empty)) as u32) & 0xF
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        filled_slots_scalar(count)
    }
}

/// [`filled_slots`] one slot at a time (the reference, and the form off x86-64).
#[cfg(any(test, not(target_arch = "x86_64")))]
#[inline(always)]
fn filled_slots_scalar(count: &[u32; 4]) -> u32 {
    (count[0] != EMPTY) as u32
        | ((count[1] != EMPTY) as u32) << 1
        | ((count[2] != EMPTY) as u32) << 2
        | ((count[3] != EMPTY) as u32) << 3
}

/// 1 + 2γ₃: widening of the exit distance that makes the slab test conservative.
const EXIT_WIDEN: f32 = 1.0 + 2.0 * super::triangle::gamma(3);

impl Bvh4 {
    /// Collapses a BVH2 (as built by obvhs) into four-wide nodes.
    pub fn from_bvh2(b: &Bvh2) -> Bvh4 {
        if b.nodes.is_empty() {
            return Bvh4::default();
        }
        let root = &b.nodes[0];
        if root.is_leaf() {
            return Bvh4 {
                nodes: Vec::new(),
                root_leaf: Some((root.first_index, root.prim_count)),
                depth: 0,
            };
        }
        let mut out = Bvh4 {
            nodes: Vec::new(),
            root_leaf: None,
            depth: 0,
        };
        out.nodes.push(Node4::empty());
        // (bvh2 node index, bvh4 node to fill, its level counted from 1)
        let mut todo = vec![(0usize, 0usize, 1u32)];
        while let Some((n2, n4, level)) = todo.pop() {
            out.depth = out.depth.max(level);
            let node = &b.nodes[n2];
            let first = node.first_index as usize;
            let mut kids: Vec<usize> = vec![first, first + 1];
            // Open the largest inner child until there are four.
            while kids.len() < 4 {
                let mut best = None;
                let mut best_area = -1.0f32;
                for (i, &k) in kids.iter().enumerate() {
                    let c = &b.nodes[k];
                    if !c.is_leaf() {
                        let area = c.aabb().half_area();
                        if area > best_area {
                            best_area = area;
                            best = Some(i);
                        }
                    }
                }
                let Some(i) = best else { break };
                let k = kids.swap_remove(i);
                let f = b.nodes[k].first_index as usize;
                kids.push(f);
                kids.push(f + 1);
            }
            let mut filled = Node4::empty();
            for (slot, &k) in kids.iter().enumerate() {
                let c = &b.nodes[k];
                let bb = c.aabb();
                filled.min_x[slot] = bb.min.x;
                filled.min_y[slot] = bb.min.y;
                filled.min_z[slot] = bb.min.z;
                filled.max_x[slot] = bb.max.x;
                filled.max_y[slot] = bb.max.y;
                filled.max_z[slot] = bb.max.z;
                if c.is_leaf() {
                    filled.first[slot] = c.first_index;
                    filled.count[slot] = c.prim_count;
                } else {
                    let idx = out.nodes.len();
                    out.nodes.push(Node4::empty());
                    filled.first[slot] = idx as u32;
                    filled.count[slot] = 0;
                    todo.push((k, idx, level + 1));
                }
            }
            out.nodes[n4] = filled;
        }
        out
    }

    /// Rewrites every leaf's primitive range `(first, count)` (the caller relaid its
    /// primitive records).
    pub fn remap_leaves(&mut self, mut f: impl FnMut(u32, u32) -> (u32, u32)) {
        if let Some((first, count)) = self.root_leaf {
            self.root_leaf = Some(f(first, count));
        }
        for n in &mut self.nodes {
            for slot in 0..4 {
                if n.count[slot] != 0 && n.count[slot] != EMPTY {
                    (n.first[slot], n.count[slot]) = f(n.first[slot], n.count[slot]);
                }
            }
        }
    }

    /// Visits the leaves a ray may hit within `(tmin, tmax)`, near to far. `leaf(first, count)`
    /// tests the primitives and returns the new `tmax` (shrink it on a hit for closest-hit
    /// queries), or `None` to stop traversal (any-hit queries).
    #[inline(always)]
    pub fn traverse(
        &self,
        ray: &SlabRay,
        tmin: f32,
        tmax: f32,
        leaf: impl FnMut(u32, u32) -> Option<f32>,
    ) {
        if 3 * (self.depth as usize) < STACK {
            self.traverse_impl::<false, true>(ray, tmin, tmax, leaf)
        } else {
            self.traverse_impl::<true, true>(ray, tmin, tmax, leaf)
        }
    }

    /// Visits the leaves a ray may hit within `(tmin, tmax)` in no particular order, for
    /// any-hit queries: `leaf(first, count)` returns false to stop. The set of leaves visited
    /// when none stops is that of [`traverse`](Self::traverse) with a fixed `tmax` (each
    /// node's test depends only on the ray and the interval), so a boolean any-hit answer
    /// cannot depend on the order; skipping the near-to-far sort saves work per node.
    #[inline(always)]
    pub fn traverse_any(
        &self,
        ray: &SlabRay,
        tmin: f32,
        tmax: f32,
        mut leaf: impl FnMut(u32, u32) -> bool,
    ) {
        let f = |first, count| leaf(first, count).then_some(tmax);
        if 3 * (self.depth as usize) < STACK {
            self.traverse_impl::<false, false>(ray, tmin, tmax, f)
        } else {
            self.traverse_impl::<true, false>(ray, tmin, tmax, f)
        }
    }

    /// [`traverse`](Self::traverse); `SPILL = false` only for trees whose pending entries fit
    /// the fixed stack (then the spill vector is never touched; the fixed stack's indexing is
    /// still bounds-checked). `ORDERED = false` pushes hit children unsorted
    /// ([`traverse_any`](Self::traverse_any)).
    #[inline(always)]
    fn traverse_impl<const SPILL: bool, const ORDERED: bool>(
        &self,
        ray: &SlabRay,
        tmin: f32,
        mut tmax: f32,
        mut leaf: impl FnMut(u32, u32) -> Option<f32>,
    ) {
        if let Some((f, c)) = self.root_leaf {
            leaf(f, c);
            return;
        }
        if self.nodes.is_empty() {
            return;
        }
        // Entries: (first, count, t_enter); count == 0 marks an inner node.
        // Uninitialised: zeroing 3 KB per ray would cost more than the traversal of a small
        // scene. Only entries below `sp` are ever read, and each was written before.
        let mut stack = [MaybeUninit::<(u32, u32, f32)>::uninit(); STACK];
        let mut sp = 0usize;
        // The entry to visit next. After a node test it holds the nearest hit child instead
        // of pushing it and popping it straight back: the visiting order is unchanged.
        let mut next = Some((0u32, 0u32, tmin));
        let vtmin = Vec4::splat(tmin);
        // Entries beyond the fixed stack (pathologically deep trees) spill here, keeping LIFO
        // order: while it is non-empty, pushes and pops use it. No allocation unless needed.
        let mut spill: Vec<(u32, u32, f32)> = Vec::new();
        loop {
            let (first, count, t_enter) = if let Some(e) = next.take() {
                e
            } else if let Some(e) = if SPILL { spill.pop() } else { None } {
                e
            } else if sp > 0 {
                sp -= 1;
                // SAFETY: every slot below the stack pointer has been written (pushes write
                // before incrementing `sp`, and `sp` only decreases by popping).
                unsafe { stack[sp].assume_init() }
            } else {
                break;
            };
            if t_enter > tmax {
                continue;
            }
            if count != 0 {
                match leaf(first, count) {
                    Some(t) => tmax = t,
                    None => return,
                }
                continue;
            }
            let n = &self.nodes[first as usize];
            let tx0 = (n.min_x - ray.ox) * ray.idx;
            let tx1 = (n.max_x - ray.ox) * ray.idx;
            let ty0 = (n.min_y - ray.oy) * ray.idy;
            let ty1 = (n.max_y - ray.oy) * ray.idy;
            let tz0 = (n.min_z - ray.oz) * ray.idz;
            let tz1 = (n.max_z - ray.oz) * ray.idz;
            // `a.min(b)`/`a.max(b)` return b when a is NaN (SSE semantics; scalar f32::min/max
            // ignore NaN too), so NaN slabs never constrain: keep the NaN-able value first.
            let vtmax = Vec4::splat(tmax);
            let t_near = tx0.min(tx1).max(ty0.min(ty1).max(tz0.min(tz1).max(vtmin)));
            let t_far = tx0.max(tx1).min(ty0.max(ty1).min(tz0.max(tz1).min(vtmax))) * EXIT_WIDEN;
            // Empty slots pass the slab test (their inverted boxes do not constrain): mask them
            // without branches.
            let filled = filled_slots(&n.count);
            let mut hit = t_near.cmple(t_far).bitmask() & filled;
            if hit == 0 {
                continue;
            }
            let tn = t_near.to_array();
            let mut order = [0usize; 4];
            let mut k = 0;
            // Hit slots in ascending order, as a loop over all four would meet them.
            while hit != 0 {
                let slot = hit.trailing_zeros() as usize;
                hit &= hit - 1;
                let mut j = k;
                if ORDERED {
                    // Insertion sort by descending t_near: pushed far to near, so the
                    // nearest is visited first.
                    while j > 0 && tn[order[j - 1]] < tn[slot] {
                        order[j] = order[j - 1];
                        j -= 1;
                    }
                }
                order[j] = slot;
                k += 1;
            }
            let entry = |slot: usize| (n.first[slot], n.count[slot], tn[slot]);
            for &slot in &order[..k - 1] {
                if !SPILL || (sp < STACK && spill.is_empty()) {
                    stack[sp].write(entry(slot));
                    sp += 1;
                } else {
                    spill.push(entry(slot));
                }
            }
            next = Some(entry(order[k - 1]));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filled_slots_matches_the_scalar_mask() {
        // Every pattern of empty slots, with counts that are 0 (inner nodes), small, large and
        // one below the sentinel in the filled slots.
        for pattern in 0u32..16 {
            for (i, fill) in [0u32, 1, 7, 1 << 31, EMPTY - 1].into_iter().enumerate() {
                let mut count = [0u32; 4];
                for (slot, c) in count.iter_mut().enumerate() {
                    *c = if pattern & (1 << slot) != 0 {
                        fill.wrapping_add(slot as u32 * i as u32) % EMPTY
                    } else {
                        EMPTY
                    };
                }
                assert_eq!(filled_slots(&count), pattern, "{count:?}");
                assert_eq!(filled_slots_scalar(&count), pattern, "{count:?}");
            }
        }
    }
}
