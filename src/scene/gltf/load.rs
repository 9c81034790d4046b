//! From a validated document to an [`Asset`]: the node forest, the default scene,
//! meshes, skins, cameras, lights, materials and animation tracks, each checked
//! once so that evaluation cannot fail on the input.

use super::accessor::{self, Use};
use super::anim::{Interpolation, Track};
use super::read::{self, Budget, Document};
use super::*;
use crate::error::Result;
use gltf::json;
use json::accessor::Type;
use json::validation::Checked;
use std::collections::{HashMap, HashSet};

pub(super) fn load(path: &Path, options: &LoadOptions) -> Result<Asset> {
    let mut budget = Budget::new();
    let doc = read::read(path, &mut budget)?;
    let root = &doc.root;
    let labels = unique_labels(
        root.nodes
            .iter()
            .enumerate()
            .map(|(i, n)| n.name.clone().filter(|s| !s.is_empty()).unwrap_or_else(|| format!("node{i}")))
            .collect(),
    );
    let nl = |i: usize| format!("node {i} (`{}`)", labels[i]);

    // The node forest.
    let mut nodes = Vec::with_capacity(root.nodes.len());
    for (i, jn) in root.nodes.iter().enumerate() {
        nodes.push(Node {
            name: jn.name.clone(),
            label: labels[i].clone(),
            parent: None,
            children: jn.children.iter().flatten().map(|c| c.value()).collect(),
            mesh: jn.mesh.map(|m| m.value()),
            skin: jn.skin.map(|s| s.value()),
            camera: jn.camera.map(|c| c.value()),
            light: jn.extensions.as_ref().and_then(|e| e.khr_lights_punctual.as_ref()).map(|l| l.light.value()),
            local: local_transform(&doc, jn, &nl(i))?,
            weights: Vec::new(),
        });
    }
    for i in 0..nodes.len() {
        for k in 0..nodes[i].children.len() {
            let c = nodes[i].children[k];
            if c >= nodes.len() {
                return Err(doc.bad(format!("{}: child {c} does not exist", nl(i))));
            }
            if c == i {
                return Err(doc.bad(format!("{} is its own child: the node hierarchy has a cycle", nl(i))));
            }
            if let Some(p) = nodes[c].parent {
                return Err(doc.bad(format!(
                    "{} is a child of both {} and {}: glTF nodes have at most one parent",
                    nl(c),
                    nl(p),
                    nl(i)
                )));
            }
            nodes[c].parent = Some(i);
        }
    }
    let order = parents_first(&nodes).map_err(|n| {
        doc.bad(format!("the node hierarchy has a cycle through {}", nl(n)))
    })?;

    // The default scene.
    let scene = root.scene.map(|s| s.value()).or(if root.scenes.is_empty() { None } else { Some(0) });
    let roots: Vec<usize> = match scene {
        Some(s) => {
            let sc = root.scenes.get(s).ok_or_else(|| doc.bad(format!("scene {s} does not exist")))?;
            let roots: Vec<usize> = sc.nodes.iter().map(|n| n.value()).collect();
            let mut seen = HashSet::new();
            for &r in &roots {
                if r >= nodes.len() {
                    return Err(doc.bad(format!("scene {s} names node {r}, which does not exist")));
                }
                if let Some(p) = nodes[r].parent {
                    return Err(doc.bad(format!("scene {s} lists {}, which is a child of {}: scenes list root nodes", nl(r), nl(p))));
                }
                if !seen.insert(r) {
                    return Err(doc.bad(format!("scene {s} lists {} twice", nl(r))));
                }
            }
            roots
        }
        None => (0..nodes.len()).filter(|&i| nodes[i].parent.is_none()).collect(),
    };
    let mut scene_nodes = Vec::new();
    let mut stack: Vec<usize> = roots.iter().rev().copied().collect();
    while let Some(n) = stack.pop() {
        scene_nodes.push(n);
        stack.extend(nodes[n].children.iter().rev());
    }

    let cameras = cameras(&doc)?;
    let lights = lights(&doc)?;
    let materials = material::materials(&doc, &mut budget)?;

    // Meshes and skins of the default scene.
    let mut meshes: Vec<Option<Mesh>> = vec![None; root.meshes.len()];
    let mut skins: Vec<Option<Skin>> = vec![None; root.skins.len()];
    for &n in &scene_nodes {
        if let Some(m) = nodes[n].mesh {
            if meshes.get(m).is_some_and(Option::is_none) {
                meshes[m] = Some(mesh(&doc, &mut budget, m, &nl(n))?);
            }
        }
        if let Some(s) = nodes[n].skin {
            if skins.get(s).is_some_and(Option::is_none) {
                skins[s] = Some(skin(&doc, &mut budget, s, nodes.len())?);
            }
        }
    }
    // Per-node checks of what the node combines: weights, skin, mesh.
    for &n in &scene_nodes {
        let jn = &root.nodes[n];
        let Some(m) = nodes[n].mesh else {
            if nodes[n].skin.is_some() {
                return Err(doc.bad(format!("{} has a skin but no mesh", nl(n))));
            }
            continue;
        };
        let Some(mesh) = meshes.get(m).and_then(Option::as_ref) else {
            return Err(doc.bad(format!("{}: mesh {m} does not exist", nl(n))));
        };
        let given = match (&jn.weights, &root.meshes[m].weights) {
            (Some(w), _) => Some((w, "the node's `weights`")),
            (None, Some(w)) => Some((w, "its mesh's `weights`")),
            (None, None) => None,
        };
        nodes[n].weights = match given {
            None => vec![0.0; mesh.targets],
            Some((w, whose)) => {
                if w.len() != mesh.targets || w.iter().any(|x| !x.is_finite()) {
                    return Err(doc.bad(format!(
                        "{}: {whose} {w:?} must be {} finite numbers, one per morph target",
                        nl(n),
                        mesh.targets
                    )));
                }
                w.iter().map(|&x| x as f64).collect()
            }
        };
        if let Some(s) = nodes[n].skin {
            let Some(skin) = skins.get(s).and_then(Option::as_ref) else {
                return Err(doc.bad(format!("{}: skin {s} does not exist", nl(n))));
            };
            for (p, prim) in mesh.primitives.iter().enumerate() {
                let Some(inf) = &prim.influences else {
                    return Err(doc.bad(format!(
                        "{} has skin {s}, but primitive {p} of its mesh has no JOINTS_0 / WEIGHTS_0",
                        nl(n)
                    )));
                };
                if let Some(k) = (0..inf.joints.len())
                    .find(|&k| inf.weights[k] != 0.0 && inf.joints[k] as usize >= skin.joints.len())
                {
                    return Err(doc.bad(format!(
                        "{}: vertex {} of primitive {p} uses joint {} of skin {s}, which has {} joints",
                        nl(n),
                        k / inf.per_vertex,
                        inf.joints[k],
                        skin.joints.len()
                    )));
                }
            }
        }
    }

    let (animations, tracks) = animations(&doc, &mut budget, &nodes, &labels, options)?;
    let ignored_extensions = root
        .extensions_used
        .iter()
        .filter(|e| !SUPPORTED_EXTENSIONS.contains(&e.as_str()))
        .cloned()
        .collect();
    let mut in_scene = vec![false; nodes.len()];
    for &n in &scene_nodes {
        in_scene[n] = true;
    }
    Ok(Asset {
        source: path.to_path_buf(),
        nodes,
        order,
        roots,
        scene_nodes,
        in_scene,
        meshes,
        skins,
        cameras,
        lights,
        materials,
        animations,
        tracks,
        ignored_extensions,
    })
}

/// Labels made unique: a label that repeats gets `#<index>` appended (again, until
/// no two are equal).
fn unique_labels(mut labels: Vec<String>) -> Vec<String> {
    loop {
        let mut count: HashMap<&str, usize> = HashMap::new();
        for l in &labels {
            *count.entry(l.as_str()).or_default() += 1;
        }
        let repeated: Vec<bool> = labels.iter().map(|l| count[l.as_str()] > 1).collect();
        if !repeated.contains(&true) {
            return labels;
        }
        for (i, l) in labels.iter_mut().enumerate() {
            if repeated[i] {
                *l = format!("{l}#{i}");
            }
        }
    }
}

/// Every node, parents before children; `Err(node)` names a node on a cycle.
fn parents_first(nodes: &[Node]) -> std::result::Result<Vec<usize>, usize> {
    let mut order: Vec<usize> = (0..nodes.len()).filter(|&i| nodes[i].parent.is_none()).collect();
    let mut k = 0;
    while k < order.len() {
        let n = order[k];
        order.extend(nodes[n].children.iter().copied());
        k += 1;
    }
    if order.len() == nodes.len() {
        return Ok(order);
    }
    // Every node not reached has a parent, and following parents from it never
    // reaches a root: it ends on a cycle.
    let mut reached = vec![false; nodes.len()];
    for &n in &order {
        reached[n] = true;
    }
    let start = (0..nodes.len()).find(|&i| !reached[i]).unwrap_or(0);
    let mut seen = vec![false; nodes.len()];
    let mut n = start;
    while !seen[n] {
        seen[n] = true;
        n = nodes[n].parent.unwrap_or(n);
    }
    Err(n)
}

fn finite3(v: [f32; 3]) -> Option<DVec3> {
    v.iter().all(|x| x.is_finite()).then(|| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64))
}

/// A unit quaternion from stored `[x, y, z, w]`, normalised; `None` when not
/// finite or zero.
pub(super) fn unit_quat(q: [f64; 4]) -> Option<DQuat> {
    let len = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    (len.is_finite() && len > 0.0).then(|| DQuat::from_xyzw(q[0] / len, q[1] / len, q[2] / len, q[3] / len))
}

fn local_transform(doc: &Document, jn: &json::Node, label: &str) -> Result<LocalTransform> {
    if let Some(m) = jn.matrix {
        if jn.translation.is_some() || jn.rotation.is_some() || jn.scale.is_some() {
            return Err(doc.bad(format!("{label} has both `matrix` and translation/rotation/scale")));
        }
        if m.iter().any(|x| !x.is_finite()) {
            return Err(doc.bad(format!("{label}: `matrix` {m:?} is not finite")));
        }
        // Column-major; the bottom row must be (0, 0, 0, 1).
        let near = |a: f32, b: f32| (a - b).abs() <= 1e-6;
        if !(near(m[3], 0.0) && near(m[7], 0.0) && near(m[11], 0.0) && near(m[15], 1.0)) {
            return Err(doc.bad(format!(
                "{label}: `matrix` is not affine (its bottom row is [{}, {}, {}, {}])",
                m[3], m[7], m[11], m[15]
            )));
        }
        let c = |k: usize| DVec3::new(m[4 * k] as f64, m[4 * k + 1] as f64, m[4 * k + 2] as f64);
        return Ok(LocalTransform::Matrix(DAffine3::from_cols(c(0), c(1), c(2), c(3))));
    }
    let translation = finite3(jn.translation.unwrap_or([0.0; 3]))
        .ok_or_else(|| doc.bad(format!("{label}: `translation` is not finite")))?;
    let scale = finite3(jn.scale.unwrap_or([1.0; 3])).ok_or_else(|| doc.bad(format!("{label}: `scale` is not finite")))?;
    let r = jn.rotation.map_or([0.0, 0.0, 0.0, 1.0], |q| q.0);
    let rotation = unit_quat(r.map(|x| x as f64))
        .ok_or_else(|| doc.bad(format!("{label}: `rotation` {r:?} is not a rotation quaternion")))?;
    Ok(LocalTransform::Trs { translation, rotation, scale })
}

fn cameras(doc: &Document) -> Result<Vec<Camera>> {
    let mut out = Vec::new();
    for (i, c) in doc.root.cameras.iter().enumerate() {
        let label = match &c.name {
            Some(n) => format!("camera {i} (`{n}`)"),
            None => format!("camera {i}"),
        };
        let bad = |m: &str| doc.bad(format!("{label}: {m}"));
        let projection = match (c.type_, &c.perspective, &c.orthographic) {
            (Checked::Valid(json::camera::Type::Perspective), Some(p), _) => {
                let yfov = p.yfov as f64;
                if !(yfov > 0.0 && yfov < std::f64::consts::PI) {
                    return Err(bad(&format!("`yfov` {yfov} is not between 0 and π")));
                }
                let znear = p.znear as f64;
                if !(znear > 0.0 && znear.is_finite()) {
                    return Err(bad(&format!("`znear` {znear} is not positive")));
                }
                let zfar = p.zfar.map(|z| z as f64);
                if zfar.is_some_and(|z| !(z > znear && z.is_finite())) {
                    return Err(bad("`zfar` is not beyond `znear`"));
                }
                let aspect_ratio = p.aspect_ratio.map(|a| a as f64);
                if aspect_ratio.is_some_and(|a| !(a > 0.0 && a.is_finite())) {
                    return Err(bad("`aspectRatio` is not positive"));
                }
                Projection::Perspective { yfov, aspect_ratio, znear, zfar }
            }
            (Checked::Valid(json::camera::Type::Orthographic), _, Some(o)) => {
                let v = [o.xmag, o.ymag, o.znear, o.zfar].map(|x| x as f64);
                if v.iter().any(|x| !x.is_finite()) || v[0] == 0.0 || v[1] == 0.0 || v[2] < 0.0 || v[3] <= v[2] {
                    return Err(bad("its orthographic parameters are out of range"));
                }
                Projection::Orthographic { xmag: v[0], ymag: v[1], znear: v[2], zfar: v[3] }
            }
            (Checked::Valid(json::camera::Type::Perspective), None, _) => return Err(bad("no `perspective`")),
            (Checked::Valid(json::camera::Type::Orthographic), _, None) => return Err(bad("no `orthographic`")),
            (Checked::Invalid, _, _) => return Err(bad("invalid `type`")),
        };
        out.push(Camera { name: c.name.clone(), projection });
    }
    Ok(out)
}

fn lights(doc: &Document) -> Result<Vec<Light>> {
    use json::extensions::scene::khr_lights_punctual as k;
    let Some(list) = doc.root.extensions.as_ref().and_then(|e| e.khr_lights_punctual.as_ref()) else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    for (i, l) in list.lights.iter().enumerate() {
        let label = match &l.name {
            Some(n) => format!("KHR_lights_punctual light {i} (`{n}`)"),
            None => format!("KHR_lights_punctual light {i}"),
        };
        let bad = |m: String| doc.bad(format!("{label}: {m}"));
        let color = finite3(l.color).filter(|c| c.min_element() >= 0.0).ok_or_else(|| bad(format!("`color` {:?} is not a colour", l.color)))?;
        let intensity = l.intensity as f64;
        if !(intensity >= 0.0 && intensity.is_finite()) {
            return Err(bad(format!("`intensity` {intensity} is not a finite, non-negative number")));
        }
        let range = l.range.map(|r| r as f64);
        if range.is_some_and(|r| !(r > 0.0 && r.is_finite())) {
            return Err(bad("`range` is not positive".into()));
        }
        let kind = match l.type_ {
            Checked::Valid(k::Type::Directional) => LightKind::Directional,
            Checked::Valid(k::Type::Point) => LightKind::Point,
            Checked::Valid(k::Type::Spot) => {
                let Some(spot) = &l.spot else { return Err(bad("a spot light without `spot`".into())) };
                let (inner, outer) = (spot.inner_cone_angle as f64, spot.outer_cone_angle as f64);
                if !(inner >= 0.0 && inner < outer && outer <= std::f64::consts::FRAC_PI_2) {
                    return Err(bad(format!(
                        "cone angles inner {inner}, outer {outer}: they must satisfy 0 ≤ inner < outer ≤ π/2"
                    )));
                }
                LightKind::Spot { inner_cone_angle: inner, outer_cone_angle: outer }
            }
            Checked::Invalid => return Err(bad("invalid `type`".into())),
        };
        out.push(Light { name: l.name.clone(), kind, color: color.to_array(), intensity, range });
    }
    Ok(out)
}

fn mode_name(m: json::mesh::Mode) -> &'static str {
    use json::mesh::Mode::*;
    match m {
        Points => "POINTS",
        Lines => "LINES",
        LineLoop => "LINE_LOOP",
        LineStrip => "LINE_STRIP",
        Triangles => "TRIANGLES",
        TriangleStrip => "TRIANGLE_STRIP",
        TriangleFan => "TRIANGLE_FAN",
    }
}

fn v3(a: [f32; 3]) -> Vec3 {
    Vec3::from_array(a)
}

/// Decodes mesh `m` (first used by `user`, named in messages).
fn mesh(doc: &Document, budget: &mut Budget, m: usize, user: &str) -> Result<Mesh> {
    let jm = doc.root.meshes.get(m).ok_or_else(|| doc.bad(format!("{user}: mesh {m} does not exist")))?;
    let mesh_label = match &jm.name {
        Some(n) => format!("mesh {m} (`{n}`)"),
        None => format!("mesh {m}"),
    };
    let targets = jm.primitives.first().map_or(0, |p| p.targets.as_ref().map_or(0, Vec::len));
    let mut primitives = Vec::with_capacity(jm.primitives.len());
    for (p, jp) in jm.primitives.iter().enumerate() {
        let here = format!("{user}, {mesh_label} primitive {p}");
        let mode = match jp.mode {
            Checked::Valid(mode) => mode,
            Checked::Invalid => return Err(doc.bad(format!("{here}: invalid `mode`"))),
        };
        use json::mesh::Mode;
        if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
            return Err(doc.unsupported(format!(
                "{here} has mode {}: staa imports only triangles (TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN)",
                mode_name(mode)
            )));
        }
        let mut position = None;
        let mut normal = None;
        let mut texcoords = BTreeMap::new();
        let mut joints: BTreeMap<u32, usize> = BTreeMap::new();
        let mut weights: BTreeMap<u32, usize> = BTreeMap::new();
        for (semantic, &acc) in &jp.attributes {
            use json::mesh::Semantic;
            match semantic {
                Checked::Valid(Semantic::Positions) => position = Some(acc.value()),
                Checked::Valid(Semantic::Normals) => normal = Some(acc.value()),
                Checked::Valid(Semantic::TexCoords(k)) => {
                    texcoords.insert(*k, acc.value());
                }
                Checked::Valid(Semantic::Joints(k)) => {
                    joints.insert(*k, acc.value());
                }
                Checked::Valid(Semantic::Weights(k)) => {
                    weights.insert(*k, acc.value());
                }
                // Tangents, colours, application attributes: not imported.
                _ => {}
            }
        }
        let Some(position) = position else {
            return Err(doc.bad(format!("{here} has no POSITION")));
        };
        let attr = |name: &str| {
            let here = here.clone();
            let name = name.to_string();
            move || format!("{here} {name}")
        };
        let positions: Vec<Vec3> =
            accessor::floats::<3>(doc, budget, position, Type::Vec3, Use::Quantized, &attr("POSITION"))?
                .into_iter()
                .map(v3)
                .collect();
        let n = positions.len();
        let same_count = |count: usize, name: &str| -> Result<()> {
            if count != n {
                return Err(doc.bad(format!("{here}: {name} has {count} elements, POSITION {n}")));
            }
            Ok(())
        };
        let normals = match normal {
            Some(a) => {
                let v: Vec<Vec3> = accessor::floats::<3>(doc, budget, a, Type::Vec3, Use::Quantized, &attr("NORMAL"))?
                    .into_iter()
                    .map(v3)
                    .collect();
                same_count(v.len(), "NORMAL")?;
                Some(v)
            }
            None => None,
        };
        let mut uv_sets = BTreeMap::new();
        for (&k, &a) in &texcoords {
            let name = format!("TEXCOORD_{k}");
            let v: Vec<Vec2> = accessor::floats::<2>(doc, budget, a, Type::Vec2, Use::Quantized, &attr(&name))?
                .into_iter()
                .map(Vec2::from_array)
                .collect();
            same_count(v.len(), &name)?;
            uv_sets.insert(k, v);
        }
        let influences = if joints.is_empty() && weights.is_empty() {
            None
        } else {
            let sets: Vec<u32> = joints.keys().copied().collect();
            if sets != weights.keys().copied().collect::<Vec<_>>() {
                return Err(doc.bad(format!("{here}: JOINTS_n and WEIGHTS_n sets do not pair up")));
            }
            let per_vertex = 4 * sets.len();
            budget.take(n as u64 * per_vertex as u64 * 8, &attr("skin influences")).map_err(|e| doc.bad(e))?;
            let mut js = vec![0u32; n * per_vertex];
            let mut ws = vec![0f32; n * per_vertex];
            for (s, k) in sets.iter().enumerate() {
                let jn = format!("JOINTS_{k}");
                let wn = format!("WEIGHTS_{k}");
                let j = accessor::uints::<4>(doc, budget, joints[k], Type::Vec4, Use::Joint, &attr(&jn))?;
                let w = accessor::floats::<4>(doc, budget, weights[k], Type::Vec4, Use::Normalized, &attr(&wn))?;
                same_count(j.len(), &jn)?;
                same_count(w.len(), &wn)?;
                for v in 0..n {
                    for c in 0..4 {
                        if w[v][c] < 0.0 {
                            return Err(doc.bad(format!("{here}: {wn} of vertex {v} is negative")));
                        }
                        js[v * per_vertex + 4 * s + c] = j[v][c];
                        ws[v * per_vertex + 4 * s + c] = w[v][c];
                    }
                }
            }
            Some(Influences { per_vertex, joints: js, weights: ws })
        };

        let indices: Vec<u32> = match jp.indices {
            Some(a) => accessor::uints::<1>(doc, budget, a.value(), Type::Scalar, Use::Index, &attr("indices"))?
                .into_iter()
                .map(|[i]| i)
                .collect(),
            None => {
                budget.take(n as u64 * 4, &attr("indices")).map_err(|e| doc.bad(e))?;
                (0..n as u32).collect()
            }
        };
        if let Some(bad) = indices.iter().position(|&i| i as usize >= n) {
            return Err(doc.bad(format!("{here}: index {bad} is {}, but there are {n} vertices", indices[bad])));
        }
        budget.take(indices.len() as u64 * 12, &attr("triangles")).map_err(|e| doc.bad(e))?;
        let triangles = match mode {
            Mode::TriangleStrip | Mode::TriangleFan if indices.len() < 3 => {
                return Err(doc.bad(format!("{here}: a {} of {} vertices", mode_name(mode), indices.len())))
            }
            // glTF 2.0 §3.7.2.1: strip p_i = {v_i, v_{i+(1+i%2)}, v_{i+(2−i%2)}},
            // fan p_i = {v_{i+1}, v_{i+2}, v_0}.
            Mode::TriangleStrip => (0..indices.len() - 2)
                .map(|i| [indices[i], indices[i + 1 + i % 2], indices[i + 2 - i % 2]])
                .collect(),
            Mode::TriangleFan => (0..indices.len() - 2).map(|i| [indices[i + 1], indices[i + 2], indices[0]]).collect(),
            _ => {
                if indices.len() % 3 != 0 {
                    return Err(doc.bad(format!("{here}: {} indices are not whole triangles", indices.len())));
                }
                indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect()
            }
        };

        let jt = jp.targets.as_deref().unwrap_or(&[]);
        if jt.len() != targets {
            return Err(doc.bad(format!(
                "{here} has {} morph targets, primitive 0 of the mesh {targets}: they must agree",
                jt.len()
            )));
        }
        let mut morph = Vec::with_capacity(jt.len());
        for (t, target) in jt.iter().enumerate() {
            let mut read = |a: Option<json::Index<json::Accessor>>, name: &str| -> Result<Option<Vec<Vec3>>> {
                let Some(a) = a else { return Ok(None) };
                let name = format!("morph target {t} {name}");
                let v: Vec<Vec3> = accessor::floats::<3>(doc, budget, a.value(), Type::Vec3, Use::Quantized, &attr(&name))?
                    .into_iter()
                    .map(v3)
                    .collect();
                same_count(v.len(), &name)?;
                Ok(Some(v))
            };
            let positions = read(target.positions, "POSITION")?;
            let normals = read(target.normals, "NORMAL")?;
            morph.push(MorphTarget { positions, normals });
        }
        primitives.push(Primitive {
            material: jp.material.map(|m| m.value()),
            positions,
            normals,
            texcoords: uv_sets,
            triangles,
            targets: morph,
            influences,
        });
    }
    Ok(Mesh { name: jm.name.clone(), primitives, targets })
}

fn skin(doc: &Document, budget: &mut Budget, s: usize, node_count: usize) -> Result<Skin> {
    let js = doc.root.skins.get(s).ok_or_else(|| doc.bad(format!("skin {s} does not exist")))?;
    let label = match &js.name {
        Some(n) => format!("skin {s} (`{n}`)"),
        None => format!("skin {s}"),
    };
    let joints: Vec<usize> = js.joints.iter().map(|j| j.value()).collect();
    if joints.is_empty() {
        return Err(doc.bad(format!("{label} has no joints")));
    }
    if let Some(j) = joints.iter().find(|&&j| j >= node_count) {
        return Err(doc.bad(format!("{label}: joint node {j} does not exist")));
    }
    let inverse_bind = match js.inverse_bind_matrices {
        None => vec![DAffine3::IDENTITY; joints.len()],
        Some(a) => {
            let what = || format!("{label} inverseBindMatrices");
            let m = accessor::floats::<16>(doc, budget, a.value(), Type::Mat4, Use::Float, &what)?;
            if m.len() < joints.len() {
                return Err(doc.bad(format!("{}: {} matrices for {} joints", what(), m.len(), joints.len())));
            }
            m.iter()
                .take(joints.len())
                .enumerate()
                .map(|(k, m)| {
                    let near = |a: f32, b: f32| (a - b).abs() <= 1e-5;
                    if !(near(m[3], 0.0) && near(m[7], 0.0) && near(m[11], 0.0) && near(m[15], 1.0)) {
                        return Err(doc.bad(format!("{}: matrix {k} is not affine", what())));
                    }
                    let c = |i: usize| DVec3::new(m[4 * i] as f64, m[4 * i + 1] as f64, m[4 * i + 2] as f64);
                    Ok(DAffine3::from_cols(c(0), c(1), c(2), c(3)))
                })
                .collect::<Result<Vec<_>>>()?
        }
    };
    Ok(Skin { name: js.name.clone(), joints, inverse_bind })
}

/// The animations' summaries and the played tracks per node.
fn animations(
    doc: &Document,
    budget: &mut Budget,
    nodes: &[Node],
    node_labels: &[String],
    options: &LoadOptions,
) -> Result<(Vec<Animation>, Vec<NodeTracks>)> {
    let root = &doc.root;
    let labels = unique_labels(
        root.animations
            .iter()
            .enumerate()
            .map(|(i, a)| a.name.clone().filter(|s| !s.is_empty()).unwrap_or_else(|| format!("animation{i}")))
            .collect(),
    );
    let chosen = match &options.animation {
        None => None,
        Some(name) => Some(
            (0..labels.len())
                .find(|&i| labels[i] == *name)
                .or_else(|| (0..labels.len()).find(|&i| root.animations[i].name.as_deref() == Some(name)))
                .ok_or_else(|| {
                    doc.bad(format!(
                        "no animation named `{name}` (the file has {})",
                        if labels.is_empty() { "none".to_string() } else { labels.iter().map(|l| format!("`{l}`")).collect::<Vec<_>>().join(", ") }
                    ))
                })?,
        ),
    };
    let mut tracks = vec![NodeTracks::default(); nodes.len()];
    // Which animation set each (node, property), for conflict messages.
    let mut owner: HashMap<(usize, u8), usize> = HashMap::new();
    let mut out = Vec::with_capacity(root.animations.len());
    for (ai, a) in root.animations.iter().enumerate() {
        let plays = chosen.is_none_or(|c| c == ai);
        let al = format!("animation {ai} (`{}`)", labels[ai]);
        let (mut start, mut end) = (f64::INFINITY, f64::NEG_INFINITY);
        for (ci, ch) in a.channels.iter().enumerate() {
            let here = format!("{al} channel {ci}");
            let node = ch.target.node.value();
            let Some(n) = nodes.get(node) else {
                return Err(doc.bad(format!("{here}: node {node} does not exist")));
            };
            let nl = format!("node {node} (`{}`)", node_labels[node]);
            use json::animation::Property;
            let Checked::Valid(property) = ch.target.path else {
                return Err(doc.bad(format!("{here}: invalid target `path`")));
            };
            if matches!(n.local, LocalTransform::Matrix(_)) && property != Property::MorphTargetWeights {
                return Err(doc.bad(format!("{here} animates {nl}, which has a `matrix`: glTF animates only TRS nodes")));
            }
            let sampler = a
                .samplers
                .get(ch.sampler.value())
                .ok_or_else(|| doc.bad(format!("{here}: sampler {} does not exist", ch.sampler.value())))?;
            let interpolation = match sampler.interpolation {
                Checked::Valid(json::animation::Interpolation::Step) => Interpolation::Step,
                Checked::Valid(json::animation::Interpolation::Linear) => Interpolation::Linear,
                Checked::Valid(json::animation::Interpolation::CubicSpline) => Interpolation::CubicSpline,
                Checked::Invalid => return Err(doc.bad(format!("{here}: invalid `interpolation`"))),
            };
            let times_what = || format!("{here} input (keyframe times)");
            let times: Vec<f64> =
                accessor::floats::<1>(doc, budget, sampler.input.value(), Type::Scalar, Use::Float, &times_what)?
                    .into_iter()
                    .map(|[t]| t as f64)
                    .collect();
            if let Some(k) = (1..times.len()).find(|&k| times[k] <= times[k - 1]) {
                return Err(doc.bad(format!(
                    "{}: keyframe times must increase, but time {k} is {} after {}",
                    times_what(),
                    times[k],
                    times[k - 1]
                )));
            }
            start = start.min(times[0]);
            end = end.max(times[times.len() - 1]);
            let (width, code) = match property {
                Property::Translation | Property::Scale => (3, if property == Property::Translation { 0 } else { 2 }),
                Property::Rotation => (4, 1),
                Property::MorphTargetWeights => {
                    let targets = n
                        .mesh
                        .and_then(|m| root.meshes.get(m))
                        .and_then(|m| m.primitives.first())
                        .map_or(0, |p| p.targets.as_ref().map_or(0, Vec::len));
                    if targets == 0 {
                        return Err(doc.bad(format!("{here} animates the morph weights of {nl}, which has no morph targets")));
                    }
                    (targets, 3)
                }
            };
            let per_key = if interpolation == Interpolation::CubicSpline { 3 } else { 1 };
            let out_what = || format!("{here} output");
            let output = sampler.output.value();
            let values: Vec<f64> = match property {
                Property::Translation | Property::Scale => {
                    accessor::floats::<3>(doc, budget, output, Type::Vec3, Use::Float, &out_what)?
                        .into_iter()
                        .flatten()
                        .map(f64::from)
                        .collect()
                }
                Property::Rotation => accessor::floats::<4>(doc, budget, output, Type::Vec4, Use::Normalized, &out_what)?
                    .into_iter()
                    .flatten()
                    .map(f64::from)
                    .collect(),
                Property::MorphTargetWeights => {
                    accessor::floats::<1>(doc, budget, output, Type::Scalar, Use::Normalized, &out_what)?
                        .into_iter()
                        .flatten()
                        .map(f64::from)
                        .collect()
                }
            };
            let want = times.len() * per_key * width;
            if values.len() != want {
                return Err(doc.bad(format!(
                    "{}: {} values for {} keyframes ({} per keyframe expected)",
                    out_what(),
                    values.len(),
                    times.len(),
                    per_key * width
                )));
            }
            let track = Track { times, values, width, interpolation, rotation: property == Property::Rotation };
            if track.rotation {
                for k in 0..track.times.len() {
                    let at = (k * per_key + per_key / 2) * 4;
                    let q = [track.values[at], track.values[at + 1], track.values[at + 2], track.values[at + 3]];
                    if unit_quat(q).is_none() {
                        return Err(doc.bad(format!("{}: keyframe {k} is not a rotation quaternion: {q:?}", out_what())));
                    }
                }
            }
            if !plays {
                continue;
            }
            if let Some(&other) = owner.get(&(node, code)) {
                let what = ["translation", "rotation", "scale", "morph weights"][code as usize];
                return Err(doc.bad(if other == ai {
                    format!("{al} animates the {what} of {nl} twice")
                } else {
                    format!(
                        "the {what} of {nl} is animated by both {} and {al}: choose one animation by name",
                        format_args!("animation {other} (`{}`)", labels[other])
                    )
                }));
            }
            owner.insert((node, code), ai);
            let slot = &mut tracks[node];
            match property {
                Property::Translation => slot.translation = Some(track),
                Property::Rotation => slot.rotation = Some(track),
                Property::Scale => slot.scale = Some(track),
                Property::MorphTargetWeights => slot.weights = Some(track),
            }
        }
        if a.channels.is_empty() {
            (start, end) = (0.0, 0.0);
        }
        out.push(Animation { name: a.name.clone(), label: labels[ai].clone(), start, end, plays });
    }
    Ok((out, tracks))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_become_unique() {
        let l = unique_labels(vec!["a".into(), "b".into(), "a".into(), "a#2".into()]);
        assert_eq!(l.len(), 4);
        let set: HashSet<&String> = l.iter().collect();
        assert_eq!(set.len(), 4, "{l:?}");
        assert_eq!(l[1], "b");
    }
}
