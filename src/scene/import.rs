//! glTF → [`Scene`]: world transforms, triangle assembly, accessor decoding, normals.
//!
//! Rules (glTF 2.0 §3.5 node hierarchy, §3.7.2 primitive modes, §3.7.2.1 attributes):
//!
//! * **Scene choice**: `scene_index`, else the asset's `scene`, else `scenes[0]`. An asset with no
//!   `scenes` at all is treated as one scene made of every parentless node (the spec leaves such
//!   assets to the application; baking them is more useful than refusing).
//! * **Hierarchy**: a node's world matrix is `parent_world × local`, local = `matrix` (column-major)
//!   or T × R × S (quaternion x, y, z, w, normalised). A node listed as a child twice, a node with
//!   two parents, a cycle, or a scene root that has a parent is an error at its JSON pointer.
//! * **Triangles**: mode 4 (TRIANGLES), 5 (TRIANGLE_STRIP: triangle i is (i, i+1, i+2) for even i,
//!   (i, i+2, i+1) for odd i) and 6 (TRIANGLE_FAN: (i+1, i+2, 0)), indexed or not. Modes 0–3 are
//!   reported once per mesh primitive in [`Scene::skipped`]. Degenerate triangles are kept; an
//!   index ≥ the vertex count, a TRIANGLES count that is not a multiple of 3, a missing or
//!   non-finite POSITION, and a world transform that overflows are errors. When the world matrix has a negative determinant the
//!   winding is reversed so every output triangle is counter-clockwise seen from its front.
//! * **Normals from the file** go to world space by the inverse transpose of the upper 3×3 and are
//!   renormalised. A zero-length or non-finite normal (in the file, or after the transform) is
//!   replaced by the face normal of the first non-degenerate triangle that uses the vertex, else
//!   by +Y.
//! * **No NORMAL**: the spec asks for flat shading, so each vertex takes the face normal of its
//!   triangle. If some vertex is used by more than one triangle corner the primitive is unwelded:
//!   output vertex list = the triangle corners in order, triangles = [3k, 3k+1, 3k+2] and
//!   [`Placement::unweld`] maps output vertices to source vertices. Otherwise (every vertex used at
//!   most once, e.g. a non-indexed mesh) the vertices are kept and `unweld` is `None`. Degenerate
//!   triangles and unused vertices get +Y.
//! * **Skins and morph targets** are baked in the bind pose: the mesh node's own world matrix is
//!   used, joints and inverse bind matrices are ignored, and no morph weights are applied (the
//!   base POSITION/NORMAL).
//! * **`EXT_mesh_gpu_instancing`**: a node whose mesh is instanced places it once per instance
//!   and not at the node itself, instance i at `node_world × T_i·R_i·S_i` (its TRANSLATION,
//!   ROTATION, SCALE elements; absent ones are identity). Every instance occludes every other.
//!   The attributes must share one count; ROTATION is a float or normalized VEC4 quaternion
//!   (renormalised; zero length is an error).

use super::accessor::{self, Decoded};
use super::asset::{SourceAsset, UNSUPPORTED_EXTENSIONS};
use super::json::{array_len, element, Obj};
use super::{Placement, Scene, Skipped};
use crate::error::{Error, Result};
use glam::{DMat3, DMat4, DQuat, DVec3, Vec3};
use std::collections::HashMap;
use std::rc::Rc;

/// The glTF extension that places a node's mesh once per instance.
pub const GPU_INSTANCING: &str = "EXT_mesh_gpu_instancing";

/// Builds the world-space scene of `scene_index` (default scene when `None`).
pub fn import(asset: &SourceAsset, scene_index: Option<usize>) -> Result<Scene> {
    let (nodes, parent) = parse_nodes(asset)?;
    let roots = scene_roots(asset, &nodes, &parent, scene_index)?;
    let mut scene = Scene::default();
    let mut cache: HashMap<(usize, usize), Option<Rc<LocalPrim>>> = HashMap::new();

    // Depth-first, pre-order, children in file order: deterministic placement order.
    let mut stack: Vec<(usize, DMat4)> =
        roots.iter().rev().map(|&r| (r, DMat4::IDENTITY)).collect();
    while let Some((n, parent)) = stack.pop() {
        let Some(node) = nodes.get(n) else { continue };
        let world = parent * node.local;
        for &c in node.children.iter().rev() {
            stack.push((c, world));
        }
        let Some(mesh) = node.mesh else { continue };
        let worlds: Vec<(Option<usize>, DMat4)> = match &node.instances {
            None => vec![(None, world)],
            Some(list) => list
                .iter()
                .enumerate()
                .map(|(i, m)| (Some(i), world * *m))
                .collect(),
        };
        let mesh_ptr = format!("/nodes/{n}/mesh");
        let (mptr, mv) = element(&asset.path, &asset.json, "meshes", mesh, &mesh_ptr)?;
        let m = Obj::new(&asset.path, &mptr, mv)?;
        let prims = m
            .opt_array("primitives")?
            .ok_or_else(|| m.err("missing required member \"primitives\""))?;
        for p in 0..prims.len() {
            let entry = match cache.get(&(mesh, p)) {
                Some(e) => e.clone(),
                None => {
                    let e = load_primitive(asset, mesh, p)?;
                    if let Err(mode) = &e {
                        scene.skipped.push(Skipped {
                            mesh,
                            primitive: p,
                            mode,
                        });
                    }
                    let e = e.ok().map(Rc::new);
                    cache.insert((mesh, p), e.clone());
                    e
                }
            };
            let Some(prim) = entry else { continue };
            for &(instance, world) in &worlds {
                let mut placed = place(&prim, n, mesh, p, &world);
                placed.instance = instance;
                if !placed.positions.iter().all(|v| v.is_finite()) {
                    let at = match instance {
                        Some(i) => {
                            format!("/nodes/{n}/extensions/EXT_mesh_gpu_instancing (instance {i})")
                        }
                        None => format!("/nodes/{n}"),
                    };
                    return Err(Error::invalid_at(
                        &asset.path,
                        at,
                        "the world transform makes vertex positions non-finite",
                    ));
                }
                scene.placements.push(placed);
            }
        }
    }
    Ok(scene)
}

/// A node as parsed: local matrix, children, mesh, GPU instances.
struct Node {
    local: DMat4,
    children: Vec<usize>,
    mesh: Option<usize>,
    /// `EXT_mesh_gpu_instancing`: each instance's T·R·S, applied before `local`'s world.
    instances: Option<Vec<DMat4>>,
}

/// The nodes and each node's parent; errors on multiple parents and cycles.
fn parse_nodes(asset: &SourceAsset) -> Result<(Vec<Node>, Vec<Option<usize>>)> {
    let path = &asset.path;
    let root = Obj::new(path, "", &asset.json)?;
    let list = root.opt_array("nodes")?.map_or(&[][..], Vec::as_slice);
    let count = list.len();
    let mut nodes = Vec::with_capacity(count);
    let mut parent: Vec<Option<usize>> = vec![None; count];
    for (i, v) in list.iter().enumerate() {
        let ptr = format!("/nodes/{i}");
        let o = Obj::new(path, &ptr, v)?;
        let local = local_matrix(&o)?;
        let mut children = Vec::new();
        for (j, c) in o
            .opt_array("children")?
            .map_or(&[][..], Vec::as_slice)
            .iter()
            .enumerate()
        {
            let cptr = format!("{ptr}/children/{j}");
            let at = |m: String| Error::invalid_at(path, cptr.as_str(), m);
            let c = c
                .as_u64()
                .and_then(|c| usize::try_from(c).ok())
                .ok_or_else(|| at("must be a non-negative integer".into()))?;
            if c >= count {
                return Err(at(format!(
                    "references nodes[{c}], but the asset has {count} nodes"
                )));
            }
            if c == i {
                return Err(at(format!("node {i} is its own child (cycle)")));
            }
            if let Some(p) = parent[c] {
                return Err(at(format!(
                    "node {c} has more than one parent (nodes {p} and {i}); the node graph must be a forest"
                )));
            }
            parent[c] = Some(i);
            children.push(c);
        }
        let mesh = o.opt_usize("mesh")?;
        let instances = match mesh {
            Some(_) => gpu_instances(asset, &o)?,
            None => None,
        };
        nodes.push(Node {
            local,
            children,
            mesh,
            instances,
        });
    }
    // With at most one parent each, any cycle is a closed loop of parent links.
    let mut state = vec![0u8; count]; // 0 unvisited, 1 on the current chain, 2 done
    for start in 0..count {
        let mut chain = Vec::new();
        let mut cur = start;
        loop {
            match state[cur] {
                2 => break,
                1 => {
                    return Err(Error::invalid_at(
                        path,
                        format!("/nodes/{cur}"),
                        "the node hierarchy contains a cycle",
                    ))
                }
                _ => {
                    state[cur] = 1;
                    chain.push(cur);
                    match parent[cur] {
                        Some(p) => cur = p,
                        None => break,
                    }
                }
            }
        }
        for c in chain {
            state[c] = 2;
        }
    }
    Ok((nodes, parent))
}

/// The instance transforms T·R·S of node `o`'s `EXT_mesh_gpu_instancing`, if it has one.
fn gpu_instances(asset: &SourceAsset, o: &Obj) -> Result<Option<Vec<DMat4>>> {
    let path = &asset.path;
    let Some((eptr, ext)) = o
        .opt_obj("extensions")?
        .and_then(|(p, e)| Some((p, e.get(GPU_INSTANCING)?)))
    else {
        return Ok(None);
    };
    let ext_ptr = format!("{eptr}/{GPU_INSTANCING}");
    let ext = Obj::new(path, &ext_ptr, ext)?;
    let (aptr, attrs) = ext
        .opt_obj("attributes")?
        .ok_or_else(|| ext.err("missing required member \"attributes\""))?;
    let attrs = Obj::new(path, &aptr, attrs)?;
    let mut count = None;
    let mut read = |name: &str, components: usize| -> Result<Option<Vec<f32>>> {
        let Some(index) = attrs.opt_usize(name)? else {
            return Ok(None);
        };
        let d = accessor::read_f32(asset, index)?;
        if d.components != components {
            return Err(attrs.err_key(
                name,
                format!(
                    "must be a VEC{components} accessor, has {} components",
                    d.components
                ),
            ));
        }
        match count {
            Some(c) if c != d.count => {
                return Err(attrs.err_key(
                    name,
                    format!(
                        "has {} elements, another instancing attribute has {c}",
                        d.count
                    ),
                ))
            }
            _ => count = Some(d.count),
        }
        Ok(Some(d.data))
    };
    let t = read("TRANSLATION", 3)?;
    let r = read("ROTATION", 4)?;
    let s = read("SCALE", 3)?;
    let count = count.unwrap_or(0);
    let mut out = Vec::with_capacity(count);
    for i in 0..count {
        let v3 = |a: &Option<Vec<f32>>, d: f64| {
            a.as_ref().map_or(DVec3::splat(d), |a| {
                DVec3::new(a[3 * i] as f64, a[3 * i + 1] as f64, a[3 * i + 2] as f64)
            })
        };
        let q = match &r {
            None => DQuat::IDENTITY,
            Some(r) => {
                let q = DQuat::from_xyzw(
                    r[4 * i] as f64,
                    r[4 * i + 1] as f64,
                    r[4 * i + 2] as f64,
                    r[4 * i + 3] as f64,
                );
                let len = q.length();
                if !(len > 1e-12 && len.is_finite()) {
                    return Err(attrs.err_key(
                        "ROTATION",
                        format!("instance {i}: rotation quaternion has zero length"),
                    ));
                }
                q / len
            }
        };
        out.push(DMat4::from_scale_rotation_translation(
            v3(&s, 1.0),
            q,
            v3(&t, 0.0),
        ));
    }
    Ok(Some(out))
}

/// `matrix` or T·R·S of a node.
fn local_matrix(o: &Obj) -> Result<DMat4> {
    let m = o.opt_numbers("matrix", 16)?;
    let t = o.opt_numbers("translation", 3)?;
    let r = o.opt_numbers("rotation", 4)?;
    let s = o.opt_numbers("scale", 3)?;
    if let Some(m) = m {
        if t.is_some() || r.is_some() || s.is_some() {
            return Err(o.err("node has both matrix and translation/rotation/scale"));
        }
        let mut a = [0.0; 16];
        a.copy_from_slice(&m);
        return Ok(DMat4::from_cols_array(&a));
    }
    let t = t.map_or(DVec3::ZERO, |t| DVec3::new(t[0], t[1], t[2]));
    let s = s.map_or(DVec3::ONE, |s| DVec3::new(s[0], s[1], s[2]));
    let r = match r {
        None => DQuat::IDENTITY,
        Some(q) => {
            let q = DQuat::from_xyzw(q[0], q[1], q[2], q[3]);
            let len = q.length();
            if !(len > 1e-12 && len.is_finite()) {
                return Err(o.err_key("rotation", "rotation quaternion has zero length"));
            }
            q / len
        }
    };
    Ok(DMat4::from_scale_rotation_translation(s, r, t))
}

/// The root nodes of the chosen scene.
fn scene_roots(
    asset: &SourceAsset,
    nodes: &[Node],
    parent: &[Option<usize>],
    index: Option<usize>,
) -> Result<Vec<usize>> {
    let path = &asset.path;
    let root = Obj::new(path, "", &asset.json)?;
    let n_scenes = array_len(&asset.json, "scenes");
    let chosen = match index {
        Some(i) if i < n_scenes => Some(i),
        Some(i) => {
            return Err(Error::invalid_at(
                path,
                "/scenes",
                format!("scene {i} was requested, but the asset has {n_scenes} scenes"),
            ))
        }
        None => match root.opt_usize("scene")? {
            Some(i) if i < n_scenes => Some(i),
            Some(i) => {
                return Err(root.err_key(
                    "scene",
                    format!("references scenes[{i}], but the asset has {n_scenes} scenes"),
                ))
            }
            None if n_scenes > 0 => Some(0),
            None => None,
        },
    };
    let Some(si) = chosen else {
        // No scenes: every parentless node.
        return Ok((0..nodes.len())
            .filter(|&i| parent.get(i).is_some_and(Option::is_none))
            .collect());
    };
    let (sptr, sv) = element(path, &asset.json, "scenes", si, "/scenes")?;
    let so = Obj::new(path, &sptr, sv)?;
    let mut roots = Vec::new();
    let mut seen = vec![false; nodes.len()];
    for (j, v) in so
        .opt_array("nodes")?
        .map_or(&[][..], Vec::as_slice)
        .iter()
        .enumerate()
    {
        let at = |m: String| Error::invalid_at(path, format!("{sptr}/nodes/{j}"), m);
        let r = v
            .as_u64()
            .and_then(|c| usize::try_from(c).ok())
            .ok_or_else(|| at("must be a non-negative integer".into()))?;
        if r >= nodes.len() {
            return Err(at(format!(
                "references nodes[{r}], but the asset has {} nodes",
                nodes.len()
            )));
        }
        if let Some(Some(p)) = parent.get(r) {
            return Err(at(format!(
                "node {r} is a child of node {p}, not a root node"
            )));
        }
        if std::mem::replace(&mut seen[r], true) {
            return Err(at(format!("node {r} is listed twice")));
        }
        roots.push(r);
    }
    Ok(roots)
}

/// A triangle primitive in its mesh's local space, ready to be placed.
struct LocalPrim {
    positions: Vec<DVec3>,
    /// File normals (local), or `None` for flat normals.
    normals: Option<Vec<DVec3>>,
    triangles: Vec<[u32; 3]>,
    unweld: Option<Vec<u32>>,
    material: Option<usize>,
}

const MODE_NAMES: [&str; 4] = ["POINTS", "LINES", "LINE_LOOP", "LINE_STRIP"];

/// Decodes `meshes[mesh].primitives[p]`; `Ok(Err(mode))` for a non-triangle mode.
fn load_primitive(
    asset: &SourceAsset,
    mesh: usize,
    p: usize,
) -> Result<std::result::Result<LocalPrim, &'static str>> {
    let path = &asset.path;
    let ptr = format!("/meshes/{mesh}/primitives/{p}");
    let v = asset
        .json
        .pointer(&ptr)
        .ok_or_else(|| Error::invalid_at(path, ptr.as_str(), "no such primitive"))?;
    let o = Obj::new(path, &ptr, v)?;
    let mode = match primitive_mode(&o)? {
        Ok(mode) => mode,
        Err(name) => return Ok(Err(name)),
    };
    let (aptr, attrs) = o
        .opt_obj("attributes")?
        .ok_or_else(|| o.err("missing required member \"attributes\""))?;
    let attrs = Obj::new(path, &aptr, attrs)?;
    let (mut positions, normals) = read_position_normal(asset, &attrs)?;
    let vcount = positions.len();
    let indices = read_primitive_indices(asset, &o, &attrs, vcount)?;
    let mut triangles = assemble_triangles(&o, mode, &indices)?;
    let material = match o.opt_usize("material")? {
        Some(mi) => {
            element(
                path,
                &asset.json,
                "materials",
                mi,
                &format!("{ptr}/material"),
            )?;
            Some(mi)
        }
        None => None,
    };

    let unweld = if normals.is_none() {
        unweld_shared(&o, &mut positions, &mut triangles)?
    } else {
        None
    };
    Ok(Ok(LocalPrim {
        positions,
        normals,
        triangles,
        unweld,
        material,
    }))
}

/// The primitive's `mode` (glTF §5.24.4; default 4, TRIANGLES): `Ok(Ok(4..=6))` for triangles,
/// strips and fans, `Ok(Err(name))` for points and lines. Compressed geometry is rejected first.
fn primitive_mode(o: &Obj) -> Result<std::result::Result<usize, &'static str>> {
    if let Some(ext) = o.get("extensions") {
        if let Some(name) = UNSUPPORTED_EXTENSIONS
            .iter()
            .find(|n| ext.get(**n).is_some())
        {
            return Err(Error::unsupported(
                o.path,
                format!(
                    "{} uses {name}: compressed geometry is not supported",
                    o.pointer
                ),
            ));
        }
    }
    let mode = o.opt_usize("mode")?.unwrap_or(4);
    match mode {
        0..=3 => Ok(Err(MODE_NAMES[mode])),
        4..=6 => Ok(Ok(mode)),
        _ => Err(o.err_key("mode", format!("invalid primitive mode {mode}"))),
    }
}

/// POSITION (required, every value finite) and NORMAL (optional, as many as POSITION) of the
/// primitive's `attrs`.
fn read_position_normal(
    asset: &SourceAsset,
    attrs: &Obj,
) -> Result<(Vec<DVec3>, Option<Vec<DVec3>>)> {
    let aptr = attrs.pointer;
    let pos_index = attrs
        .opt_usize("POSITION")?
        .ok_or_else(|| attrs.err("missing POSITION (required for triangle primitives)"))?;
    let pos = read_vec3(asset, pos_index, &format!("{aptr}/POSITION"))?;
    let vcount = pos.len();
    if let Some(i) = pos.iter().position(|p| !p.is_finite()) {
        return Err(Error::invalid_at(
            &asset.path,
            format!("/accessors/{pos_index}"),
            format!("POSITION {i} is not finite"),
        ));
    }
    let normals = match attrs.opt_usize("NORMAL")? {
        None => None,
        Some(ni) => {
            let n = read_vec3(asset, ni, &format!("{aptr}/NORMAL"))?;
            if n.len() != vcount {
                return Err(attrs.err_key(
                    "NORMAL",
                    format!("NORMAL has {} elements but POSITION has {vcount}", n.len()),
                ));
            }
            Some(n)
        }
    };
    Ok((pos, normals))
}

/// The primitive's `indices`, each checked to be below `vcount`, or 0..`vcount` without them.
fn read_primitive_indices(
    asset: &SourceAsset,
    o: &Obj,
    attrs: &Obj,
    vcount: usize,
) -> Result<Vec<u32>> {
    Ok(match o.opt_usize("indices")? {
        Some(ii) => {
            element(
                &asset.path,
                &asset.json,
                "accessors",
                ii,
                &format!("{}/indices", o.pointer),
            )?;
            let idx = accessor::read_indices(asset, ii)?;
            if let Some((k, &bad)) = idx.iter().enumerate().find(|(_, &x)| x as usize >= vcount) {
                return Err(o.err_key(
                    "indices",
                    format!(
                        "index {bad} at position {k} of accessors[{ii}] is out of range ({vcount} vertices)"
                    ),
                ));
            }
            idx
        }
        None => {
            let n = u32::try_from(vcount)
                .map_err(|_| attrs.err_key("POSITION", "too many vertices"))?;
            (0..n).collect()
        }
    })
}

/// Triangles of `indices` by `mode` (glTF §3.7.2.1): 4 TRIANGLES (a multiple of 3 indices),
/// 5 TRIANGLE_STRIP (every other triangle flipped to keep the winding), 6 TRIANGLE_FAN.
fn assemble_triangles(o: &Obj, mode: usize, indices: &[u32]) -> Result<Vec<[u32; 3]>> {
    let n = indices.len();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let ix = |k: usize| indices.get(k).copied().unwrap_or(0);
    match mode {
        4 => {
            if n % 3 != 0 {
                return Err(o.err(format!(
                    "TRIANGLES primitive has {n} vertices/indices, not a multiple of 3"
                )));
            }
            triangles.extend(indices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        }
        5 => {
            for i in 0..n.saturating_sub(2) {
                triangles.push(if i % 2 == 0 {
                    [ix(i), ix(i + 1), ix(i + 2)]
                } else {
                    [ix(i), ix(i + 2), ix(i + 1)]
                });
            }
        }
        _ => {
            for i in 0..n.saturating_sub(2) {
                triangles.push([ix(i + 1), ix(i + 2), ix(0)]);
            }
        }
    }
    Ok(triangles)
}

/// For flat normals every triangle needs its own vertices: when some vertex is shared, replaces
/// `positions` and `triangles` by one vertex per triangle corner and returns the map to the
/// source vertices; else leaves them as they are.
fn unweld_shared(
    o: &Obj,
    positions: &mut Vec<DVec3>,
    triangles: &mut Vec<[u32; 3]>,
) -> Result<Option<Vec<u32>>> {
    let mut uses = vec![0u8; positions.len()];
    let mut shared = false;
    for &v in triangles.iter().flatten() {
        let u = &mut uses[v as usize];
        if *u > 0 {
            shared = true;
            break;
        }
        *u = 1;
    }
    if !shared {
        return Ok(None);
    }
    let map: Vec<u32> = triangles.iter().flatten().copied().collect();
    *positions = map.iter().map(|&v| positions[v as usize]).collect();
    let t = u32::try_from(triangles.len())
        .ok()
        .and_then(|t| t.checked_mul(3))
        .ok_or_else(|| o.err("too many triangles"))?;
    *triangles = (0..t / 3).map(|k| [3 * k, 3 * k + 1, 3 * k + 2]).collect();
    Ok(Some(map))
}

/// A VEC3 accessor as f64 vectors.
fn read_vec3(asset: &SourceAsset, index: usize, referrer: &str) -> Result<Vec<DVec3>> {
    // A dangling index is reported where it is written, not at `/accessors`.
    element(&asset.path, &asset.json, "accessors", index, referrer)?;
    let Decoded {
        components, data, ..
    } = accessor::read_f32(asset, index)?;
    if components != 3 {
        return Err(Error::invalid_at(
            &asset.path,
            referrer,
            format!("accessors[{index}] must be VEC3 ({components} components)"),
        ));
    }
    Ok(data
        .chunks_exact(3)
        .map(|c| DVec3::new(f64::from(c[0]), f64::from(c[1]), f64::from(c[2])))
        .collect())
}

/// Places `prim` with `world`: positions, normals and winding in world space.
fn place(prim: &LocalPrim, node: usize, mesh: usize, primitive: usize, world: &DMat4) -> Placement {
    let wpos: Vec<DVec3> = prim
        .positions
        .iter()
        .map(|&p| world.transform_point3(p))
        .collect();
    let m3 = DMat3::from_mat4(*world);
    let flip = m3.determinant() < 0.0;
    let triangles: Vec<[u32; 3]> = prim
        .triangles
        .iter()
        .map(|&[a, b, c]| if flip { [a, c, b] } else { [a, b, c] })
        .collect();
    let face = |t: &[u32; 3]| -> Option<DVec3> {
        let p = |i: u32| wpos.get(i as usize).copied().unwrap_or(DVec3::ZERO);
        let n = (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0]));
        let len = n.length();
        (len > 0.0 && len.is_finite()).then(|| n / len)
    };
    let mut normals: Vec<Option<DVec3>> = match &prim.normals {
        Some(ns) => {
            let inv_t = m3.inverse().transpose();
            ns.iter()
                .map(|&n| {
                    let w = inv_t * n;
                    let len = w.length();
                    (len > 0.0 && len.is_finite()).then(|| w / len)
                })
                .collect()
        }
        None => vec![None; wpos.len()],
    };
    // Flat normals (no NORMAL: every vertex is in at most one triangle) and fallbacks for bad
    // file normals: the first non-degenerate adjacent triangle's face normal, else +Y.
    if normals.iter().any(Option::is_none) {
        for t in &triangles {
            if t.iter()
                .any(|&v| matches!(normals.get(v as usize), Some(None)))
            {
                if let Some(f) = face(t) {
                    for &v in t {
                        if let Some(slot @ None) = normals.get_mut(v as usize) {
                            *slot = Some(f);
                        }
                    }
                }
            }
        }
    }
    Placement {
        node,
        mesh,
        primitive,
        instance: None,
        positions: wpos.iter().map(|p| p.as_vec3()).collect(),
        normals: normals
            .iter()
            .map(|n| n.map_or(Vec3::Y, |n| n.as_vec3()))
            .collect(),
        triangles,
        unweld: prim.unweld.clone(),
        material: prim.material,
    }
}
