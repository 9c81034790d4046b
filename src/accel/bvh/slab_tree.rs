//! The pure-Rust broad phase of the analytic method's candidates: a 2D BVH over
//! the image-plane boxes of the scene's [`Slabs`], answering "which slabs meet this
//! rectangle" (a block of film, then filtered per sample by shared code).
//!
//! Built with the same binned SAH as the ray BVH (module `build`), on boxes that
//! are flat in `z` and span the whole shutter, so the splits are in `x` and `y`
//! only. Leaves keep a copy of their slabs' boxes next to the slab indices, so a
//! query reads one contiguous array per leaf.

use super::build::{self, BuildPrim, BvhOptions};
use super::node::{Node, NodePair, MAX_INDEX, TIME_STEPS};
use crate::accel::slabs::{overlaps, Rect2, Slabs};
use crate::{Error, Result};

/// Traversal stack entries: the builder bounds the depth by `MAX_SAH_DEPTH` SAH
/// levels plus at most 28 median levels (as for the ray BVH).
const STACK_SIZE: usize = 80;
const _: () = assert!(build::MAX_SAH_DEPTH as usize + 29 < STACK_SIZE);

#[derive(Debug)]
pub struct SlabTree {
    root: Node,
    pairs: Vec<NodePair>,
    /// Leaf order: the box of each slab and its index in [`Slabs`].
    leaves: Vec<(Rect2, u32)>,
}

impl SlabTree {
    pub fn empty() -> SlabTree {
        SlabTree { root: Node::default(), pairs: Vec::new(), leaves: Vec::new() }
    }

    pub fn new(slabs: &Slabs) -> Result<SlabTree> {
        if slabs.len() > MAX_INDEX {
            return Err(Error::NotSupported(format!(
                "{} candidate slabs; the BVH holds at most {MAX_INDEX}",
                slabs.len()
            )));
        }
        let mut prims: Vec<BuildPrim> = slabs
            .boxes()
            .iter()
            .enumerate()
            .map(|(i, b)| BuildPrim::new([b[0], b[1], 0.0], [b[2], b[3], 0.0], 0, TIME_STEPS as u16, i as u32))
            .collect();
        if prims.is_empty() {
            return Ok(SlabTree { root: Node::default(), pairs: Vec::new(), leaves: Vec::new() });
        }
        let opts = BvhOptions { time_splits: false, max_leaf: 8, ..BvhOptions::default() };
        let (root, pairs) = build::build(&mut prims, &opts);
        let leaves = prims.iter().map(|p| (slabs.box_of(p.index), p.index)).collect();
        Ok(SlabTree { root, pairs, leaves })
    }

    /// Appends the index of every slab whose box meets `rect` (unordered).
    pub fn query(&self, rect: Rect2, out: &mut Vec<u32>) {
        if self.leaves.is_empty() {
            return;
        }
        let meets = |n: &Node| n.lo[0] <= rect[2] && rect[0] <= n.hi[0] && n.lo[1] <= rect[3] && rect[1] <= n.hi[1];
        let mut stack = [Node::default(); STACK_SIZE];
        let mut top = 0usize;
        let mut node = self.root;
        if !meets(&node) {
            return;
        }
        loop {
            if node.is_leaf() {
                let first = node.index();
                for (b, i) in &self.leaves[first..first + node.count()] {
                    if overlaps(b, &rect) {
                        out.push(*i);
                    }
                }
            } else {
                let [l, r] = self.pairs[node.index()].0;
                let (ml, mr) = (meets(&l), meets(&r));
                if ml && mr {
                    stack[top] = r;
                    top += 1;
                    node = l;
                    continue;
                } else if ml {
                    node = l;
                    continue;
                } else if mr {
                    node = r;
                    continue;
                }
            }
            if top == 0 {
                break;
            }
            top -= 1;
            node = stack[top];
        }
    }

    pub fn memory_bytes(&self) -> u64 {
        (self.pairs.capacity() * std::mem::size_of::<NodePair>() + self.leaves.capacity() * 20) as u64
    }
}
