//! Evaluation at a glTF time `τ` (seconds): node transforms, morph weights, and
//! what follows from them — world-space primitives, the camera, the lights.
//!
//! The asset was checked when loaded; the only failure left is arithmetic: a world
//! transform (a chain of large scales) or a blended vertex that leaves `f64`, which
//! is reported naming the node rather than handed on as `inf`.

use super::*;
use crate::error::Error;
use crate::geometry::track::normal_matrix;

/// Every node's world transform and morph weights at one time.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    pub tau: f64,
    world: Vec<DAffine3>,
    weights: Vec<Vec<f64>>,
}

impl Pose {
    /// `world_from_node`: the node's frame in the asset's world space.
    pub fn world_from_node(&self, node: usize) -> DAffine3 {
        self.world[node]
    }

    /// The node's morph target weights (empty for a node without morph targets).
    pub fn weights(&self, node: usize) -> &[f64] {
        &self.weights[node]
    }
}

/// A primitive in world space at one time (same vertex order as [`Primitive`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PrimitiveAt {
    pub positions: Vec<DVec3>,
    /// Unit normals, when the primitive has normals.
    pub normals: Option<Vec<DVec3>>,
}

/// The selected camera at one time.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraAt {
    pub node: usize,
    pub label: String,
    /// The camera frame (rotation and translation only: the scale of the node's
    /// world transform is dropped): it looks down `−Z`, `+Y` up, `+X` right.
    pub world_from_camera: DAffine3,
    /// Vertical field of view, radians.
    pub yfov: f64,
    pub aspect_ratio: Option<f64>,
    pub znear: f64,
    pub zfar: Option<f64>,
}

impl CameraAt {
    pub fn camera_from_world(&self) -> DAffine3 {
        self.world_from_camera.inverse()
    }
}

/// A light of the default scene at one time.
#[derive(Debug, Clone, PartialEq)]
pub struct LightAt {
    pub node: usize,
    /// The node's label.
    pub label: String,
    /// Index into [`Asset::lights`].
    pub light: usize,
    pub kind: LightKind,
    pub color: [f64; 3],
    /// Lux (directional) or candela (point, spot).
    pub intensity: f64,
    pub range: Option<f64>,
    /// World-space position (meaningless for a directional light).
    pub position: DVec3,
    /// Unit world-space direction the light shines in: the node's `−Z` axis.
    pub direction: DVec3,
}

fn sample(track: &Option<Track>, tau: f64, out: &mut [f64]) -> bool {
    match track {
        Some(t) => {
            t.sample(tau, out);
            true
        }
        None => false,
    }
}

fn finite_affine(m: &DAffine3) -> bool {
    m.matrix3.is_finite() && m.translation.is_finite()
}

/// A vertex deformer for one primitive of one node at one time.
struct Deform<'a> {
    prim: &'a Primitive,
    morph: &'a [f64],
    /// `world(joint_k) · inverseBind_k` for a skinned node.
    joints: Option<Vec<DAffine3>>,
    node_world: DAffine3,
    node_normal: DMat3,
}

use glam::DMat3;

impl<'a> Deform<'a> {
    fn new(asset: &'a Asset, world: &dyn Fn(usize) -> DAffine3, morph: &'a [f64], node: usize, prim: &'a Primitive) -> Self {
        let skin = asset.nodes[node].skin.and_then(|s| asset.skin(s)).filter(|_| prim.influences.is_some());
        let joints = skin.map(|s| s.joints.iter().zip(&s.inverse_bind).map(|(&j, ib)| world(j) * *ib).collect());
        let node_world = world(node);
        Deform { prim, morph, joints, node_world, node_normal: normal_matrix(&node_world.matrix3) }
    }

    /// Position and normal after the morph targets, in the mesh's frame.
    fn morphed(&self, v: usize) -> (DVec3, Option<DVec3>) {
        let p = self.prim;
        let mut pos = p.positions[v].as_dvec3();
        let mut nrm = p.normals.as_ref().map(|n| n[v].as_dvec3());
        for (t, &w) in p.targets.iter().zip(self.morph) {
            if w == 0.0 {
                continue;
            }
            if let Some(d) = &t.positions {
                pos += d[v].as_dvec3() * w;
            }
            if let (Some(n), Some(d)) = (nrm.as_mut(), &t.normals) {
                *n += d[v].as_dvec3() * w;
            }
        }
        (pos, nrm)
    }

    /// The world-from-mesh transform of vertex `v` (blended joints, or the node's).
    fn matrix(&self, v: usize) -> Option<DAffine3> {
        let (Some(joints), Some(inf)) = (&self.joints, &self.prim.influences) else { return None };
        let k0 = v * inf.per_vertex;
        let mut m = DMat3::ZERO;
        let mut t = DVec3::ZERO;
        let mut any = false;
        for k in k0..k0 + inf.per_vertex {
            let w = inf.weights[k] as f64;
            if w == 0.0 {
                continue;
            }
            // Joint indices with a weight were checked against the skin at load for
            // the default scene's nodes; any other pairing skips what does not fit.
            let Some(j) = joints.get(inf.joints[k] as usize) else { continue };
            m += j.matrix3 * w;
            t += j.translation * w;
            any = true;
        }
        // A vertex outside every joint's influence follows its node.
        any.then_some(DAffine3 { matrix3: m, translation: t })
    }

    fn vertex(&self, v: usize) -> (DVec3, Option<DVec3>) {
        let (p, n) = self.morphed(v);
        match self.matrix(v) {
            Some(m) => (m.transform_point3(p), n.map(|n| (normal_matrix(&m.matrix3) * n).normalize_or_zero())),
            None => (self.node_world.transform_point3(p), n.map(|n| (self.node_normal * n).normalize_or_zero())),
        }
    }
}

impl Asset {
    fn error(&self, message: String) -> Error {
        Error::invalid_at(&self.source, None, message)
    }

    fn node_label(&self, n: usize) -> String {
        format!("node {n} (`{}`)", self.nodes[n].label)
    }

    /// The node's local transform at `tau` (animated parts override the rest pose).
    pub fn local_at(&self, node: usize, tau: f64) -> DAffine3 {
        match self.nodes[node].local {
            LocalTransform::Matrix(m) => m,
            LocalTransform::Trs { translation, rotation, scale } => {
                let tracks = &self.tracks[node];
                let mut v = [0.0; 4];
                let t = if sample(&tracks.translation, tau, &mut v[..3]) { DVec3::new(v[0], v[1], v[2]) } else { translation };
                let s = if sample(&tracks.scale, tau, &mut v[..3]) { DVec3::new(v[0], v[1], v[2]) } else { scale };
                let r = if sample(&tracks.rotation, tau, &mut v) {
                    // Unit already (the sampler normalises; zero keys were refused).
                    DQuat::from_xyzw(v[0], v[1], v[2], v[3])
                } else {
                    rotation
                };
                DAffine3::from_scale_rotation_translation(s, r, t)
            }
        }
    }

    /// The node's morph target weights at `tau`.
    pub fn weights_at(&self, node: usize, tau: f64) -> Vec<f64> {
        let mut w = self.nodes[node].weights.clone();
        if let Some(t) = &self.tracks[node].weights {
            w.resize(t.width, 0.0);
            t.sample(tau, &mut w);
        }
        w
    }

    /// `world_from_node` at `tau`, through the node's ancestors only.
    pub fn world_at(&self, node: usize, tau: f64) -> DAffine3 {
        let mut m = self.local_at(node, tau);
        let mut n = node;
        while let Some(p) = self.nodes[n].parent {
            m = self.local_at(p, tau) * m;
            n = p;
        }
        m
    }

    /// Every node's world transform and morph weights at `tau`.
    pub fn pose(&self, tau: f64) -> Pose {
        let mut world = vec![DAffine3::IDENTITY; self.nodes.len()];
        for &n in &self.order {
            let local = self.local_at(n, tau);
            world[n] = match self.nodes[n].parent {
                Some(p) => world[p] * local,
                None => local,
            };
        }
        let weights = (0..self.nodes.len()).map(|n| self.weights_at(n, tau)).collect();
        Pose { tau, world, weights }
    }

    /// The mesh primitive of `node` in world space at the pose's time: morph targets,
    /// then the skin (or the node's transform).
    ///
    /// `node` must be a node of the default scene that holds a mesh, and `primitive`
    /// index into it; otherwise the result is an error.
    pub fn primitive_at(&self, pose: &Pose, node: usize, primitive: usize) -> crate::Result<PrimitiveAt> {
        let prim = self.primitive(node, primitive)?;
        let world = |j: usize| pose.world[j];
        let d = Deform::new(self, &world, &pose.weights[node], node, prim);
        let n = prim.positions.len();
        let mut positions = Vec::with_capacity(n);
        let mut normals = prim.normals.as_ref().map(|_| Vec::with_capacity(n));
        for v in 0..n {
            let (p, nv) = d.vertex(v);
            positions.push(p);
            if let (Some(ns), Some(nv)) = (normals.as_mut(), nv) {
                ns.push(nv);
            }
        }
        if positions.iter().any(|p| !p.is_finite()) || normals.iter().flatten().any(|n| !n.is_finite()) {
            return Err(self.error(format!(
                "{} primitive {primitive}: world-space positions at τ = {} s are not finite (its transforms overflow)",
                self.node_label(node),
                pose.tau
            )));
        }
        Ok(PrimitiveAt { positions, normals })
    }

    fn primitive(&self, node: usize, primitive: usize) -> crate::Result<&Primitive> {
        if !self.in_scene.get(node).copied().unwrap_or(false) {
            return Err(self.error(format!("node {node} is not a node of the default scene")));
        }
        let mesh = self
            .nodes
            .get(node)
            .and_then(|n| n.mesh)
            .and_then(|m| self.mesh(m))
            .ok_or_else(|| self.error(format!("node {node} holds no mesh of the default scene")))?;
        mesh.primitives
            .get(primitive)
            .ok_or_else(|| self.error(format!("{} has no primitive {primitive}", self.node_label(node))))
    }

    /// World positions of some vertices of a primitive, with `world` giving node
    /// transforms (for [`Asset::motion_keys`], which evaluates few vertices at many
    /// times).
    pub(super) fn vertices_at(
        &self,
        world: &dyn Fn(usize) -> DAffine3,
        weights: &[f64],
        node: usize,
        prim: &Primitive,
        vertices: &[usize],
    ) -> Vec<DVec3> {
        let d = Deform::new(self, world, weights, node, prim);
        vertices.iter().map(|&v| d.vertex(v).0).collect()
    }

    /// Whether the node's triangles face their front clockwise in world space at the
    /// pose's time (a mirroring world transform, glTF 2.0 §3.7.4). For a skinned node,
    /// whether most of its joint matrices mirror.
    pub fn front_is_clockwise(&self, pose: &Pose, node: usize) -> bool {
        match self.nodes[node].skin.and_then(|s| self.skin(s)) {
            Some(skin) => {
                let mirrored = skin
                    .joints
                    .iter()
                    .zip(&skin.inverse_bind)
                    .filter(|(&j, ib)| (pose.world[j] * **ib).matrix3.determinant() < 0.0)
                    .count();
                2 * mirrored > skin.joints.len()
            }
            None => pose.world[node].matrix3.determinant() < 0.0,
        }
    }

    /// The default scene's nodes that hold a camera, in scene order.
    pub fn camera_nodes(&self) -> Vec<usize> {
        self.scene_nodes.iter().copied().filter(|&n| self.nodes[n].camera.is_some()).collect()
    }

    /// The camera to render through: the one whose node or camera is called `name`,
    /// or without a name the first of the default scene (`None` when it has none).
    /// An orthographic camera is [`Error::NotSupported`].
    pub fn select_camera(&self, name: Option<&str>) -> crate::Result<Option<usize>> {
        let all = self.camera_nodes();
        let camera_name = |n: usize| self.nodes[n].camera.and_then(|c| self.cameras.get(c)).and_then(|c| c.name.as_deref());
        let node = match name {
            None => match all.first() {
                Some(&n) => n,
                None => return Ok(None),
            },
            Some(want) => {
                let hits: Vec<usize> = all
                    .iter()
                    .copied()
                    .filter(|&n| {
                        self.nodes[n].label == want || self.nodes[n].name.as_deref() == Some(want) || camera_name(n) == Some(want)
                    })
                    .collect();
                let list = || {
                    if all.is_empty() {
                        "it has none".to_string()
                    } else {
                        format!(
                            "its cameras are on {}",
                            all.iter().map(|&n| format!("`{}`", self.nodes[n].label)).collect::<Vec<_>>().join(", ")
                        )
                    }
                };
                match hits.as_slice() {
                    [n] => *n,
                    [] => return Err(self.error(format!("no camera called `{want}` in the default scene: {}", list()))),
                    many => {
                        return Err(self.error(format!(
                            "the camera name `{want}` is ambiguous: it fits nodes {}",
                            many.iter().map(|&n| format!("`{}`", self.nodes[n].label)).collect::<Vec<_>>().join(", ")
                        )))
                    }
                }
            }
        };
        let cam = self.nodes[node].camera.and_then(|c| self.cameras.get(c));
        if let Some(Camera { projection: Projection::Orthographic { .. }, .. }) = cam {
            return Err(Error::NotSupported(format!(
                "{}: the camera on {} is orthographic; staa renders through perspective cameras only",
                self.source.display(),
                self.node_label(node)
            )));
        }
        Ok(Some(node))
    }

    /// The camera on `node` at the pose's time.
    pub fn camera_at(&self, pose: &Pose, node: usize) -> crate::Result<CameraAt> {
        let cam = self
            .nodes
            .get(node)
            .and_then(|n| n.camera)
            .and_then(|c| self.cameras.get(c))
            .ok_or_else(|| self.error(format!("node {node} holds no camera")))?;
        let Projection::Perspective { yfov, aspect_ratio, znear, zfar } = cam.projection else {
            return Err(Error::NotSupported(format!(
                "{}: the camera on {} is orthographic",
                self.source.display(),
                self.node_label(node)
            )));
        };
        let w = pose.world[node];
        // Rotation by Gram–Schmidt on the x and y axes; z completes a right-handed frame.
        let x = w.matrix3.x_axis.normalize_or_zero();
        let y = (w.matrix3.y_axis - x * x.dot(w.matrix3.y_axis)).normalize_or_zero();
        if x == DVec3::ZERO || y == DVec3::ZERO || !w.translation.is_finite() {
            return Err(self.error(format!(
                "the camera on {} has a degenerate world transform at τ = {} s",
                self.node_label(node),
                pose.tau
            )));
        }
        let world_from_camera = DAffine3 { matrix3: DMat3::from_cols(x, y, x.cross(y)), translation: w.translation };
        Ok(CameraAt {
            node,
            label: self.nodes[node].label.clone(),
            world_from_camera,
            yfov,
            aspect_ratio,
            znear,
            zfar,
        })
    }

    /// The default scene's nodes that hold a light, in scene order.
    pub fn light_nodes(&self) -> Vec<usize> {
        self.scene_nodes.iter().copied().filter(|&n| self.nodes[n].light.is_some()).collect()
    }

    /// Every light of the default scene at the pose's time.
    pub fn lights_at(&self, pose: &Pose) -> crate::Result<Vec<LightAt>> {
        let mut out = Vec::new();
        for n in self.light_nodes() {
            let Some(li) = self.nodes[n].light else { continue };
            let l = self.lights.get(li).ok_or_else(|| self.error(format!("{}: light {li} does not exist", self.node_label(n))))?;
            let w = pose.world[n];
            let direction = (w.matrix3 * DVec3::NEG_Z).normalize_or_zero();
            if direction == DVec3::ZERO || !direction.is_finite() || !finite_affine(&w) {
                return Err(self.error(format!(
                    "the light on {} has a degenerate world transform at τ = {} s",
                    self.node_label(n),
                    pose.tau
                )));
            }
            out.push(LightAt {
                node: n,
                label: self.nodes[n].label.clone(),
                light: li,
                kind: l.kind,
                color: l.color,
                intensity: l.intensity,
                range: l.range,
                position: w.translation,
                direction,
            });
        }
        Ok(out)
    }
}
