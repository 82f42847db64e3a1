//! The reference shader snippets of spec/EXT_sh_radiance_transfer/shaders parse and validate with
//! naga, compute exactly Σ L_i g_i (spec eq. 9) and unpack coefficients by the packing rule
//! (spec eq. 10): coefficient i is component i mod c of attributes[i / c]. The RGB variants
//! ("channels": 3, spec eq. 13) compute Σ L_i ⊙ (g_3i, g_3i+1, g_3i+2), value k = 3i + c being
//! component k mod c of attributes[k / c]. Baked lights (spec eq. 25) add E_j·t_j, t_j value
//! channels·n² + j of the same rule, for every light value the 3-band attributes hold.
//!
//! The coefficient → (attribute, component) mapping is read from naga's IR of each function (the
//! returned expression must be a sum of products `env[i] * attribute_k.component` and
//! `lights[j] * attribute_k.component`), so a swapped component or index in a snippet fails here.
//! The Rust mirror then evaluates exactly those terms on values packed by the spec rule and is
//! compared with the library's shading ([`shbake::shading::shade_lit`], eq. 25).

use crate::common;

use glam::DVec3;
use naga::valid::{Capabilities, ValidationFlags, Validator};
use naga::{BinaryOperator, Expression, Function, Handle, Literal, Module, Statement, TypeInner};
use shbake::math::sh::{unshadowed_transfer, Basis};
use shbake::pack::Packing;
use std::path::PathBuf;

const BANDS: usize = 3;
const N: usize = BANDS * BANDS;

fn shader_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("spec/EXT_sh_radiance_transfer/shaders")
        .join(name)
}

fn read_shader(name: &str) -> String {
    let p = shader_path(name);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// naga's GLSL front end accepts only desktop/Vulkan GLSL (#version 440/450/460) and requires
/// non-opaque uniforms to live in blocks with an explicit binding. This performs exactly that
/// mechanical GLSL ES 3.00 → Vulkan GLSL translation and nothing else: the `#version 300 es` line
/// becomes `#version 450`, and each top-level `uniform T name;` becomes a one-member std140 block
/// (members of anonymous blocks are referenced by their plain name, so the body is unchanged).
fn es300_to_vulkan_glsl(src: &str) -> String {
    let mut out = String::new();
    let mut lines = src.lines();
    assert_eq!(
        lines.next(),
        Some("#version 300 es"),
        "first line must be #version 300 es"
    );
    out.push_str("#version 450\n");
    let mut binding = 0;
    for line in lines {
        let t = line.trim();
        if let Some(decl) = t.strip_prefix("uniform ") {
            assert!(
                decl.ends_with(';'),
                "uniform declaration on one line: {line}"
            );
            out.push_str(&format!(
                "layout(std140, binding = {binding}) uniform ShbakeBlock{binding} {{ {decl} }};\n"
            ));
            binding += 1;
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    assert_eq!(
        binding, 7,
        "expected seven uniforms (matrix, uSHEnv, uSHLights, and the SH_QUANTIZED scale/offset pairs)"
    );
    out
}

fn validate(module: &Module, what: &str) {
    Validator::new(ValidationFlags::all(), Capabilities::all())
        .validate(module)
        .unwrap_or_else(|e| panic!("{what}: validation failed: {e:?}"));
}

fn parse_glsl(custom: bool) -> Module {
    parse_glsl_with(if custom { &["SH_PACKING_CUSTOM"] } else { &[] })
}

fn parse_glsl_with(defines: &[&str]) -> Module {
    let custom = defines.join("+");
    let src = es300_to_vulkan_glsl(&read_shader("sh_transfer.glsl"));
    let mut opts = naga::front::glsl::Options::from(naga::ShaderStage::Vertex);
    for d in defines {
        opts.defines.insert((*d).to_string(), "1".to_string());
    }
    let module = naga::front::glsl::Frontend::default()
        .parse(&opts, &src)
        .unwrap_or_else(|e| {
            panic!(
                "sh_transfer.glsl (custom={custom}): {}",
                e.emit_to_string(&src)
            )
        });
    validate(&module, "sh_transfer.glsl");
    module
}

fn parse_wgsl() -> Module {
    let src = read_shader("sh_transfer.wgsl");
    let module = naga::front::wgsl::parse_str(&src)
        .unwrap_or_else(|e| panic!("sh_transfer.wgsl: {}", e.emit_to_string(&src)));
    validate(&module, "sh_transfer.wgsl");
    module
}

fn function<'m>(module: &'m Module, name: &str) -> (Handle<Function>, &'m Function) {
    module
        .functions
        .iter()
        .find(|(_, f)| f.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("function {name} not found"))
}

/// One product `env[coeff] * argument_{attr + 2}[component]` of a snippet's sum, or with `light`
/// `lights[coeff] * argument_{attr + 2}[component]` (baked light `coeff`, eq. 25); `channel` is
/// `None` when the scalar multiplies all of env[coeff] (mono transfer, and every light), `Some(c)`
/// when it is component c of a `vec3(…)` multiplied component-wise with env[coeff] (RGB transfer).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct Term {
    light: bool,
    coeff: usize,
    channel: Option<usize>,
    attr: usize,
    component: usize,
}

fn literal_index(f: &Function, h: Handle<Expression>) -> Option<usize> {
    match f.expressions[h] {
        Expression::Literal(Literal::I32(i)) => usize::try_from(i).ok(),
        Expression::Literal(Literal::U32(i)) => Some(i as usize),
        Expression::Literal(Literal::AbstractInt(i)) => usize::try_from(i).ok(),
        _ => None,
    }
}

/// `base[index]` with a constant index, as (base, index).
fn constant_access(f: &Function, h: Handle<Expression>) -> Option<(Handle<Expression>, usize)> {
    match f.expressions[h] {
        Expression::AccessIndex { base, index } => Some((base, index as usize)),
        Expression::Access { base, index } => Some((base, literal_index(f, index)?)),
        _ => None,
    }
}

fn argument_index(f: &Function, h: Handle<Expression>) -> Option<usize> {
    match f.expressions[h] {
        Expression::FunctionArgument(a) => Some(a as usize),
        Expression::Splat { value, .. } => argument_index(f, value),
        _ => None,
    }
}

/// Decomposes `h` as a sum of products; argument 0 is the environment array, argument 1 the
/// lights' irradiances, arguments 2.. the packed attributes.
fn collect_terms(f: &Function, h: Handle<Expression>, out: &mut Vec<Term>) {
    match f.expressions[h] {
        Expression::Binary {
            op: BinaryOperator::Add,
            left,
            right,
        } => {
            collect_terms(f, left, out);
            collect_terms(f, right, out);
        }
        Expression::Binary {
            op: BinaryOperator::Multiply,
            left,
            right,
        } => {
            let unsplat = |h: Handle<Expression>| match f.expressions[h] {
                Expression::Splat { value, .. } => value,
                _ => h,
            };
            let (array, coeff) = constant_access(f, left).unwrap_or_else(|| {
                panic!(
                    "left factor is not env[const] or lights[const]: {:?}",
                    f.expressions[left]
                )
            });
            let light = match argument_index(f, array) {
                Some(0) => false,
                Some(1) => true,
                other => {
                    panic!("left factor must index argument 0 (env) or 1 (lights), not {other:?}")
                }
            };
            let right = unsplat(right);
            let attr_component = |h: Handle<Expression>| {
                let (attr, component) = constant_access(f, h)
                    .unwrap_or_else(|| panic!("factor is not t.c: {:?}", f.expressions[h]));
                let attr = argument_index(f, attr)
                    .and_then(|a| a.checked_sub(2))
                    .expect("factor must be a component of an attribute argument");
                (attr, component)
            };
            if let Expression::Compose { ref components, .. } = f.expressions[right] {
                assert_eq!(components.len(), 3, "vec3(…) of one value per channel");
                assert!(!light, "a light's transfer is one value");
                for (c, &h) in components.iter().enumerate() {
                    let (attr, component) = attr_component(h);
                    out.push(Term {
                        light,
                        coeff,
                        channel: Some(c),
                        attr,
                        component,
                    });
                }
            } else {
                let (attr, component) = attr_component(right);
                out.push(Term {
                    light,
                    coeff,
                    channel: None,
                    attr,
                    component,
                });
            }
        }
        ref e => panic!("unexpected expression in the radiance sum: {e:?}"),
    }
}

fn returned_value(block: &naga::Block) -> Option<Handle<Expression>> {
    block.iter().find_map(|s| match s {
        Statement::Return { value } => *value,
        Statement::Block(b) => returned_value(b),
        _ => None,
    })
}

/// The terms of the sum that function `name` returns.
fn terms_of(module: &Module, name: &str) -> Vec<Term> {
    let (_, f) = function(module, name);
    let ret = returned_value(&f.body).unwrap_or_else(|| panic!("{name} returns nothing"));
    let mut terms = Vec::new();
    collect_terms(f, ret, &mut terms);
    terms
}

/// The light values the attributes of `values` coefficient values hold after them: the spare
/// components of the last attribute (eq. 10 continued, spec "Packing").
fn light_slots(values: usize, packing: Packing) -> usize {
    let c = packing.components();
    values.div_ceil(c) * c - values
}

/// The terms of baked lights j = 0 … (spare components), lights[j] · attributes[k / c][k mod c]
/// with k = `values` + j (eq. 25 with eq. 10).
fn light_terms(values: usize, packing: Packing) -> impl Iterator<Item = Term> {
    let c = packing.components();
    (0..light_slots(values, packing)).map(move |j| Term {
        light: true,
        coeff: j,
        channel: None,
        attr: (values + j) / c,
        component: (values + j) % c,
    })
}

/// Asserts the terms are exactly {env[i] · attributes[i / c][i mod c]} for i < n² and the light
/// terms after them ([`light_terms`]), each once.
fn assert_spec_mapping(terms: &[Term], packing: Packing, what: &str) {
    let c = packing.components();
    let mut got = terms.to_vec();
    got.sort();
    let mut want: Vec<Term> = (0..N)
        .map(|i| Term {
            light: false,
            coeff: i,
            channel: None,
            attr: i / c,
            component: i % c,
        })
        .chain(light_terms(N, packing))
        .collect();
    want.sort();
    assert_eq!(
        got, want,
        "{what}: coefficient → attribute mapping differs from the spec"
    );
}

/// Asserts the terms are exactly {env[i]_c · attributes[k / c][k mod c]}, k = 3i + ch, for i < n²
/// and ch < 3, each once (spec eq. 13 with eq. 10 applied to k), and the light terms after the
/// 3n² values.
fn assert_spec_mapping_rgb(terms: &[Term], packing: Packing, what: &str) {
    let c = packing.components();
    let mut got = terms.to_vec();
    got.sort();
    let mut want: Vec<Term> = (0..N)
        .flat_map(|i| {
            (0..3).map(move |ch| Term {
                light: false,
                coeff: i,
                channel: Some(ch),
                attr: (3 * i + ch) / c,
                component: (3 * i + ch) % c,
            })
        })
        .chain(light_terms(3 * N, packing))
        .collect();
    want.sort();
    assert_eq!(
        got, want,
        "{what}: RGB coefficient → attribute mapping differs from the spec"
    );
}

/// Names of the values passed to every call of `callee` (resolving loads, globals, struct members
/// and entry-point arguments), searched in all functions and entry points.
/// Each call result (expression) → the called function and its arguments.
type CallResults =
    std::collections::HashMap<Handle<Expression>, (Handle<Function>, Vec<Handle<Expression>>)>;

/// An argument that is the result of another call is named `callee(arg, …)`, an array element
/// `name[k]` and a swizzle `name.xy`.
fn call_argument_names(module: &Module, callee: &str) -> Vec<Vec<String>> {
    let (target, _) = function(module, callee);
    let mut calls = Vec::new();
    let mut visit = |f: &Function| {
        type Call = (
            Handle<Function>,
            Vec<Handle<Expression>>,
            Option<Handle<Expression>>,
        );
        fn walk(block: &naga::Block, found: &mut Vec<Call>) {
            for s in block.iter() {
                match s {
                    Statement::Call {
                        function,
                        arguments,
                        result,
                    } => found.push((*function, arguments.clone(), *result)),
                    Statement::Block(b) => walk(b, found),
                    _ => {}
                }
            }
        }
        let mut found = Vec::new();
        walk(&f.body, &mut found);
        let results: CallResults = found
            .iter()
            .filter_map(|(func, args, r)| r.map(|r| (r, (*func, args.clone()))))
            .collect();
        for (_, args, _) in found.iter().filter(|(func, ..)| *func == target) {
            calls.push(
                args.iter()
                    .map(|&a| value_name(module, f, &results, a))
                    .collect(),
            );
        }
    };
    for (_, f) in module.functions.iter() {
        visit(f);
    }
    for ep in &module.entry_points {
        visit(&ep.function);
    }
    calls
}

fn value_name(module: &Module, f: &Function, calls: &CallResults, h: Handle<Expression>) -> String {
    match f.expressions[h] {
        Expression::Load { pointer } => value_name(module, f, calls, pointer),
        Expression::GlobalVariable(g) => {
            module.global_variables[g].name.clone().unwrap_or_default()
        }
        Expression::FunctionArgument(a) => f.arguments[a as usize].name.clone().unwrap_or_default(),
        Expression::AccessIndex { base, index } => match f.expressions[base] {
            // A member of a struct (uniform block), through a pointer or by value.
            Expression::GlobalVariable(g) => {
                match &module.types[module.global_variables[g].ty].inner {
                    TypeInner::Struct { members, .. } => {
                        members[index as usize].name.clone().unwrap_or_default()
                    }
                    _ => format!("{}[{index}]", value_name(module, f, calls, base)),
                }
            }
            // An element of an array member.
            _ => format!("{}[{index}]", value_name(module, f, calls, base)),
        },
        Expression::Access { base, index } => {
            let k = literal_index(f, index).expect("constant array index");
            format!("{}[{k}]", value_name(module, f, calls, base))
        }
        Expression::Swizzle {
            size,
            vector,
            pattern,
        } => {
            let comps: String = pattern[..size as usize]
                .iter()
                .map(|c| ['x', 'y', 'z', 'w'][*c as usize])
                .collect();
            format!("{}.{comps}", value_name(module, f, calls, vector))
        }
        Expression::CallResult(func) => {
            let (_, args) = calls.get(&h).expect("call result without its call");
            let names: Vec<String> = args
                .iter()
                .map(|&a| value_name(module, f, calls, a))
                .collect();
            format!(
                "{}({})",
                module.functions[func].name.clone().unwrap_or_default(),
                names.join(", ")
            )
        }
        ref e => panic!("cannot name call argument {e:?}"),
    }
}

/// Packs n² coefficients by the spec rule: coefficient i → component i mod c of attribute i / c,
/// unused trailing components 0 (stored as f32, like the accessors).
fn pack(g: &[f64], packing: Packing) -> Vec<Vec<f32>> {
    let c = packing.components();
    let mut attrs = vec![vec![0.0_f32; c]; g.len().div_ceil(c)];
    for (i, &v) in g.iter().enumerate() {
        attrs[i / c][i % c] = v as f32;
    }
    attrs
}

/// The snippet's arithmetic in Rust: Σ over the extracted terms of env[i] · attrs[k][c] and
/// lights[j] · attrs[k][c], in f32.
fn mirror(terms: &[Term], env: &[[f32; 3]], lights: &[[f32; 3]], attrs: &[Vec<f32>]) -> [f32; 3] {
    let mut r = [0.0_f32; 3];
    for t in terms {
        let g = attrs[t.attr][t.component];
        let factor = if t.light {
            &lights[t.coeff]
        } else {
            &env[t.coeff]
        };
        for ch in 0..3 {
            if t.channel.is_none_or(|c| c == ch) {
                r[ch] += factor[ch] * g;
            }
        }
    }
    r
}

/// Irradiances of three baked lights (every light and channel distinct).
fn test_lights() -> Vec<[f64; 3]> {
    vec![[4.3, 3.9, 3.2], [0.7, 1.9, 0.2], [2.5, 0.4, 1.1]]
}

/// A vertex's light transfer values t_j (eq. 24) for the test lights, distinct per vertex `k`.
fn test_light_values(k: usize, count: usize) -> Vec<f64> {
    (0..count)
        .map(|j| 0.31 - 0.07 * j as f64 + 0.043 * k as f64)
        .collect()
}

fn to_f32(v: &[[f64; 3]]) -> Vec<[f32; 3]> {
    v.iter()
        .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32])
        .collect()
}

/// A deliberately asymmetric environment (every coefficient and channel distinct).
fn test_env() -> Vec<[f64; 3]> {
    (0..N)
        .map(|i| {
            let x = i as f64;
            [
                0.9 - 0.23 * x + 0.011 * x * x,
                0.4 + 0.17 * (x * 1.3).sin(),
                -0.3 + 0.29 * (x * 0.7).cos(),
            ]
        })
        .collect()
}

fn test_normals() -> Vec<DVec3> {
    [
        DVec3::new(0.3, 0.8, -0.5),
        DVec3::new(-0.9, 0.1, 0.4),
        DVec3::new(0.05, -0.7, -0.7),
        DVec3::new(0.6, -0.2, 0.77),
        DVec3::new(0.0, 1.0, 0.0),
    ]
    .iter()
    .map(|n| n.normalize())
    .collect()
}

/// Runs the mirror of `terms` on every test normal, with a light value in every spare component,
/// and compares with the library's Σ L_i g_i + Σ_j E_j t_j (eq. 9 and 25).
fn check_numerics(terms: &[Term], packing: Packing, what: &str) -> f64 {
    let basis = Basis::new(BANDS);
    let env = test_env();
    let env32 = to_f32(&env);
    let slots = light_slots(N, packing);
    let lights = &test_lights()[..slots];
    let mut g = vec![0.0; N];
    let mut max_err = 0.0_f64;
    for (k, n) in test_normals().into_iter().enumerate() {
        unshadowed_transfer(&basis, n, &mut g);
        let values: Vec<f64> = g
            .iter()
            .copied()
            .chain(test_light_values(k, slots))
            .collect();
        let direct = shbake::shading::shade_lit(&values, 1, N, &env, lights);
        let shaded = mirror(terms, &env32, &to_f32(lights), &pack(&values, packing));
        for ch in 0..3 {
            let err = (f64::from(shaded[ch]) - direct[ch]).abs();
            max_err = max_err.max(err);
            assert!(
                err < 1e-5,
                "{what}: n={n:?} channel {ch}: shader {} vs direct {}",
                shaded[ch],
                direct[ch]
            );
        }
    }
    max_err
}

/// RGB version of [`check_numerics`]: channel c of each test vertex gets its own transfer (the
/// unshadowed transfer of a different normal, scaled by 1 − 0.3c), packed coefficient-major
/// (value 3i + c) with the light values after them, and the mirror is compared with
/// Σ_i L_i,c g_i,c + Σ_j E_j,c t_j (spec eq. 13 and 25).
fn check_numerics_rgb(terms: &[Term], packing: Packing, what: &str) -> f64 {
    let basis = Basis::new(BANDS);
    let env = test_env();
    let env32 = to_f32(&env);
    let slots = light_slots(3 * N, packing);
    let lights = &test_lights()[..slots];
    let normals = test_normals();
    let mut per_channel = vec![vec![0.0; N]; 3];
    let mut max_err = 0.0_f64;
    for k in 0..normals.len() {
        for (ch, g) in per_channel.iter_mut().enumerate() {
            unshadowed_transfer(&basis, normals[(k + ch) % normals.len()], g);
            g.iter_mut().for_each(|v| *v *= 1.0 - 0.3 * ch as f64);
        }
        let values: Vec<f64> = (0..3 * N)
            .map(|v| per_channel[v % 3][v / 3])
            .chain(test_light_values(k, slots))
            .collect();
        let shaded = mirror(terms, &env32, &to_f32(lights), &pack(&values, packing));
        let lit = shbake::shading::shade_lit(&values, 3, 3 * N, &env, lights);
        for ch in 0..3 {
            let direct: f64 = (0..N).map(|i| env[i][ch] * per_channel[ch][i]).sum::<f64>()
                + (0..slots)
                    .map(|j| lights[j][ch] * values[3 * N + j])
                    .sum::<f64>();
            assert!(
                (direct - lit[ch]).abs() < 1e-12,
                "eq. 13 + 25 by hand {direct} vs shade_lit {}",
                lit[ch]
            );
            let err = (f64::from(shaded[ch]) - direct).abs();
            max_err = max_err.max(err);
            assert!(
                err < 1e-5,
                "{what}: vertex {k} channel {ch}: shader {} vs direct {direct}",
                shaded[ch]
            );
        }
    }
    max_err
}

#[test]
fn glsl_texcoord_variant_validates_and_unpacks_by_the_spec_rule() {
    let m = parse_glsl(false);
    assert_eq!(m.entry_points.len(), 1);
    assert_eq!(m.entry_points[0].stage, naga::ShaderStage::Vertex);
    let terms = terms_of(&m, "shRadianceTexcoord3");
    assert_spec_mapping(&terms, Packing::Texcoord, "GLSL texcoord");
    assert_eq!(
        call_argument_names(&m, "shRadianceTexcoord3"),
        vec![vec![
            "uSHEnv",
            "uSHLights",
            "aSH0",
            "aSH1",
            "aSH2",
            "aSH3",
            "aSH4"
        ]],
        "main must pass the environment, the lights and attributes[0..5] in order"
    );
    let err = check_numerics(&terms, Packing::Texcoord, "GLSL texcoord");
    eprintln!("GLSL texcoord: max |shader − direct| = {err:.3e}");
}

#[test]
fn glsl_custom_variant_validates_and_unpacks_by_the_spec_rule() {
    let m = parse_glsl(true);
    let terms = terms_of(&m, "shRadianceCustom3");
    assert_spec_mapping(&terms, Packing::Custom, "GLSL custom");
    assert_eq!(
        call_argument_names(&m, "shRadianceCustom3"),
        vec![vec!["uSHEnv", "uSHLights", "aSHc0", "aSHc1", "aSHc2"]],
        "main must pass the environment, the lights and attributes[0..3] in order"
    );
    let err = check_numerics(&terms, Packing::Custom, "GLSL custom");
    eprintln!("GLSL custom: max |shader − direct| = {err:.3e}");
}

fn parse_glsl_rgb(src: &str) -> Module {
    let glsl = es300_to_vulkan_glsl(src);
    let mut opts = naga::front::glsl::Options::from(naga::ShaderStage::Vertex);
    opts.defines
        .insert("SH_CHANNELS_RGB".to_string(), "1".to_string());
    let module = naga::front::glsl::Frontend::default()
        .parse(&opts, &glsl)
        .unwrap_or_else(|e| panic!("sh_transfer.glsl (RGB): {}", e.emit_to_string(&glsl)));
    validate(&module, "sh_transfer.glsl (RGB)");
    module
}

#[test]
fn glsl_rgb_variant_validates_and_unpacks_by_the_spec_rule() {
    let m = parse_glsl_rgb(&read_shader("sh_transfer.glsl"));
    let terms = terms_of(&m, "shRadianceCustom3RGB");
    assert_spec_mapping_rgb(&terms, Packing::Custom, "GLSL custom RGB");
    assert_eq!(
        call_argument_names(&m, "shRadianceCustom3RGB"),
        vec![vec![
            "uSHEnv",
            "uSHLights",
            "aSHc0",
            "aSHc1",
            "aSHc2",
            "aSHc3",
            "aSHc4",
            "aSHc5",
            "aSHc6"
        ]],
        "main must pass the environment, the lights and attributes[0..7] in order"
    );
    let err = check_numerics_rgb(&terms, Packing::Custom, "GLSL custom RGB");
    eprintln!("GLSL custom RGB: max |shader − direct| = {err:.3e}");
}

/// The RGB checks are not vacuous: swapping two channels of one coefficient, or reading a mono
/// transfer's terms as RGB, is rejected.
#[test]
fn rgb_mutations_are_detected() {
    let src = read_shader("sh_transfer.glsl");
    let swapped = src.replacen(
        "env[1] * vec3(s0.w, s1.x, s1.y)",
        "env[1] * vec3(s1.x, s0.w, s1.y)",
        1,
    );
    assert_ne!(swapped, src);
    let terms = terms_of(&parse_glsl_rgb(&swapped), "shRadianceCustom3RGB");
    let r = std::panic::catch_unwind(|| assert_spec_mapping_rgb(&terms, Packing::Custom, "mutant"));
    assert!(r.is_err(), "swapped channels must fail the mapping check");
    let r = std::panic::catch_unwind(|| check_numerics_rgb(&terms, Packing::Custom, "mutant"));
    assert!(r.is_err(), "swapped channels must fail the numeric check");
    let mono = terms_of(&parse_glsl(true), "shRadianceCustom3");
    let r = std::panic::catch_unwind(|| check_numerics_rgb(&mono, Packing::Custom, "mono as RGB"));
    assert!(r.is_err(), "a mono sum must not pass as RGB");
}

#[test]
fn wgsl_validates_and_unpacks_by_the_spec_rule() {
    let m = parse_wgsl();
    let stages: Vec<_> = m
        .entry_points
        .iter()
        .map(|e| (e.name.as_str(), e.stage))
        .collect();
    assert_eq!(
        stages,
        vec![
            ("vs_texcoord", naga::ShaderStage::Vertex),
            ("vs_custom", naga::ShaderStage::Vertex),
            ("vs_custom_rgb", naga::ShaderStage::Vertex),
            ("vs_texcoord_quantized", naga::ShaderStage::Vertex),
            ("vs_custom_quantized", naga::ShaderStage::Vertex),
            ("vs_custom_rgb_quantized", naga::ShaderStage::Vertex)
        ]
    );
    assert_dequantize(&m, "sh_dequantize2");
    assert_dequantize(&m, "sh_dequantize4");
    let terms = terms_of(&m, "sh_radiance_custom3_rgb");
    assert_spec_mapping_rgb(&terms, Packing::Custom, "sh_radiance_custom3_rgb");
    assert_eq!(
        call_argument_names(&m, "sh_radiance_custom3_rgb"),
        vec![
            vec!["env", "lights", "shc0", "shc1", "shc2", "shc3", "shc4", "shc5", "shc6"]
                .into_iter()
                .map(String::from)
                .collect::<Vec<_>>(),
            quantized_args(
                ["env", "lights"],
                "sh_dequantize4",
                "shc",
                "scale",
                "offset",
                "",
                7
            ),
        ],
        "sh_radiance_custom3_rgb call arguments (plain and quantized entry points)"
    );
    let err = check_numerics_rgb(&terms, Packing::Custom, "sh_radiance_custom3_rgb");
    eprintln!("WGSL sh_radiance_custom3_rgb: max |shader − direct| = {err:.3e}");
    for (func, packing, args, quantized) in [
        (
            "sh_radiance_texcoord3",
            Packing::Texcoord,
            vec!["env", "lights", "sh0", "sh1", "sh2", "sh3", "sh4"],
            quantized_args(
                ["env", "lights"],
                "sh_dequantize2",
                "sh",
                "scale",
                "offset",
                ".xy",
                5,
            ),
        ),
        (
            "sh_radiance_custom3",
            Packing::Custom,
            vec!["env", "lights", "shc0", "shc1", "shc2"],
            quantized_args(
                ["env", "lights"],
                "sh_dequantize4",
                "shc",
                "scale",
                "offset",
                "",
                3,
            ),
        ),
    ] {
        let terms = terms_of(&m, func);
        assert_spec_mapping(&terms, packing, func);
        let args: Vec<String> = args.into_iter().map(String::from).collect();
        assert_eq!(
            call_argument_names(&m, func),
            vec![args, quantized],
            "{func} call arguments (plain and quantized entry points)"
        );
        let err = check_numerics(&terms, packing, func);
        eprintln!("WGSL {func}: max |shader − direct| = {err:.3e}");
    }
}

/// The expected arguments of a quantized call: the environment and the lights, then attribute k
/// dequantized with element k of the scale and offset arrays (spec eq. 15).
fn quantized_args(
    uniforms: [&str; 2],
    dequantize: &str,
    attr: &str,
    scale: &str,
    offset: &str,
    swizzle: &str,
    count: usize,
) -> Vec<String> {
    uniforms
        .iter()
        .map(|u| u.to_string())
        .chain((0..count).map(|k| {
            format!("{dequantize}({attr}{k}, {scale}[{k}]{swizzle}, {offset}[{k}]{swizzle})")
        }))
        .collect()
}

/// Asserts function `name(q, scale, offset)` returns offset + scale·q (spec eq. 15).
fn assert_dequantize(module: &Module, name: &str) {
    let (_, f) = function(module, name);
    let ret = returned_value(&f.body).unwrap_or_else(|| panic!("{name} returns nothing"));
    let arg = |h| argument_index(f, h);
    let product = |h: Handle<Expression>| match f.expressions[h] {
        Expression::Binary {
            op: BinaryOperator::Multiply,
            left,
            right,
        } => {
            let mut a = [arg(left), arg(right)];
            a.sort();
            a == [Some(0), Some(1)]
        }
        _ => false,
    };
    let ok = match f.expressions[ret] {
        Expression::Binary {
            op: BinaryOperator::Add,
            left,
            right,
        } => (arg(left) == Some(2) && product(right)) || (arg(right) == Some(2) && product(left)),
        _ => false,
    };
    assert!(ok, "{name} must return offset + scale * q (eq. 15)");
}

/// Σ L_i g_i + Σ_j E_j t_j through the snippet's terms on attributes dequantized as
/// offset + scale·q (what the SH_QUANTIZED path computes; the light values are quantized with
/// the coefficients, eq. 15), against the library's sum on the unquantized values: within the
/// u16 rounding bound Σ_k |factor_k| scale_k / (2·65535).
fn check_quantized_numerics(terms: &[Term], packing: Packing, what: &str) {
    let basis = Basis::new(BANDS);
    let env = test_env();
    let env32 = to_f32(&env);
    let slots = light_slots(N, packing);
    let lights = &test_lights()[..slots];
    let per = N + slots;
    let normals = test_normals();
    let mut all = Vec::new();
    for (k, &n) in normals.iter().enumerate() {
        let mut g = vec![0.0; N];
        unshadowed_transfer(&basis, n, &mut g);
        all.extend(
            g.iter()
                .chain(&test_light_values(k, slots))
                .map(|&x| x as f32),
        );
    }
    let q = shbake::pack::quantization(&all, normals.len(), per, shbake::pack::Storage::U16)
        .unwrap()
        .unwrap();
    let stored = q.quantize(&all);
    for (v, g) in all.chunks_exact(per).enumerate() {
        let deq: Vec<f64> = (0..per)
            .map(|i| q.offset[i] + q.scale[i] * f64::from(stored[v * per + i]) / 65535.0)
            .collect();
        let shaded = mirror(terms, &env32, &to_f32(lights), &pack(&deq, packing));
        let lit = shbake::shading::shade_lit(g, 1, N, &env, lights);
        for ch in 0..3 {
            let direct = lit[ch];
            let factor = |i: usize| if i < N { env[i][ch] } else { lights[i - N][ch] };
            let bound: f64 = (0..per)
                .map(|i| factor(i).abs() * q.scale[i] / (2.0 * 65535.0))
                .sum::<f64>()
                + 1e-5;
            let err = (f64::from(shaded[ch]) - direct).abs();
            assert!(
                err <= bound,
                "{what}: vertex {v} channel {ch}: {err:e} > {bound:e}"
            );
        }
    }
}

#[test]
fn glsl_quantized_variants_dequantize_by_eq_15() {
    for (defines, func, packing, quantized) in [
        (
            vec!["SH_QUANTIZED"],
            "shRadianceTexcoord3",
            Packing::Texcoord,
            quantized_args(
                ["uSHEnv", "uSHLights"],
                "shDequantize2",
                "aSH",
                "uSHScale2",
                "uSHOffset2",
                "",
                5,
            ),
        ),
        (
            vec!["SH_QUANTIZED", "SH_PACKING_CUSTOM"],
            "shRadianceCustom3",
            Packing::Custom,
            quantized_args(
                ["uSHEnv", "uSHLights"],
                "shDequantize4",
                "aSHc",
                "uSHScale4",
                "uSHOffset4",
                "",
                3,
            ),
        ),
        (
            vec!["SH_QUANTIZED", "SH_CHANNELS_RGB"],
            "shRadianceCustom3RGB",
            Packing::Custom,
            quantized_args(
                ["uSHEnv", "uSHLights"],
                "shDequantize4",
                "aSHc",
                "uSHScale4",
                "uSHOffset4",
                "",
                7,
            ),
        ),
    ] {
        let m = parse_glsl_with(&defines);
        let what = format!("GLSL {}", defines.join("+"));
        assert_dequantize(&m, "shDequantize2");
        assert_dequantize(&m, "shDequantize4");
        assert_eq!(
            call_argument_names(&m, func),
            vec![quantized],
            "{what}: main must pass attributes[k] dequantized with element k of the arrays"
        );
        let terms = terms_of(&m, func);
        if defines.contains(&"SH_CHANNELS_RGB") {
            assert_spec_mapping_rgb(&terms, packing, &what);
        } else {
            assert_spec_mapping(&terms, packing, &what);
            check_quantized_numerics(&terms, packing, &what);
        }
    }
    // Not vacuous: offset and scale swapped in the formula, or an element index shifted.
    let src = read_shader("sh_transfer.glsl");
    let swapped = src.replacen(
        "return offset + scale * q;",
        "return scale + offset * q;",
        1,
    );
    assert_ne!(swapped, src);
    let glsl = es300_to_vulkan_glsl(&swapped);
    let mut opts = naga::front::glsl::Options::from(naga::ShaderStage::Vertex);
    opts.defines.insert("SH_QUANTIZED".into(), "1".into());
    let m = naga::front::glsl::Frontend::default()
        .parse(&opts, &glsl)
        .expect("parses");
    let r = std::panic::catch_unwind(|| assert_dequantize(&m, "shDequantize2"));
    assert!(r.is_err(), "a swapped formula must fail");
    let shifted = src.replacen(
        "shDequantize2(aSH1, uSHScale2[1]",
        "shDequantize2(aSH1, uSHScale2[2]",
        1,
    );
    assert_ne!(shifted, src);
    let glsl = es300_to_vulkan_glsl(&shifted);
    let m = naga::front::glsl::Frontend::default()
        .parse(&opts, &glsl)
        .expect("parses");
    assert_ne!(
        call_argument_names(&m, "shRadianceTexcoord3"),
        vec![quantized_args(
            ["uSHEnv", "uSHLights"],
            "shDequantize2",
            "aSH",
            "uSHScale2",
            "uSHOffset2",
            "",
            5
        )]
    );
}

/// The checks above are not vacuous: a snippet with two components swapped is rejected.
#[test]
fn a_swapped_component_is_detected() {
    let src = read_shader("sh_transfer.wgsl").replacen("env[2] * t1.x", "env[2] * t1.y", 1);
    let src = src.replacen("env[3] * t1.y", "env[3] * t1.x", 1);
    let m = naga::front::wgsl::parse_str(&src).expect("mutated WGSL parses");
    let terms = terms_of(&m, "sh_radiance_texcoord3");
    let packing = Packing::Texcoord;
    let mapping_ok = std::panic::catch_unwind(|| assert_spec_mapping(&terms, packing, "mutant"));
    assert!(
        mapping_ok.is_err(),
        "swapped components must fail the mapping check"
    );
    let numerics_ok = std::panic::catch_unwind(|| check_numerics(&terms, packing, "mutant"));
    assert!(
        numerics_ok.is_err(),
        "swapped components must fail the numeric check"
    );
}

/// Eq. 25 is checked too: a light value read from the wrong component, two lights swapped, or a
/// light left out fails the mapping and the numeric checks.
#[test]
fn baked_light_mutations_are_detected() {
    let src = read_shader("sh_transfer.wgsl");
    for (from, to, func, packing) in [
        (
            "+ lights[0] * t4.y;",
            "+ lights[0] * t4.x;",
            "sh_radiance_texcoord3",
            Packing::Texcoord,
        ),
        (
            "lights[1] * s2.z + lights[2] * s2.w",
            "lights[1] * s2.w + lights[2] * s2.z",
            "sh_radiance_custom3",
            Packing::Custom,
        ),
        (
            "\n         + lights[0] * s2.y + lights[1] * s2.z + lights[2] * s2.w;",
            " + lights[1] * s2.z + lights[2] * s2.w;",
            "sh_radiance_custom3",
            Packing::Custom,
        ),
    ] {
        let mutant = src.replacen(from, to, 1);
        assert_ne!(mutant, src, "{from}");
        let m = naga::front::wgsl::parse_str(&mutant).expect("mutated WGSL parses");
        let terms = terms_of(&m, func);
        let r = std::panic::catch_unwind(|| assert_spec_mapping(&terms, packing, "mutant"));
        assert!(r.is_err(), "{to}: must fail the mapping check");
        let r = std::panic::catch_unwind(|| check_numerics(&terms, packing, "mutant"));
        assert!(r.is_err(), "{to}: must fail the numeric check");
    }
}

/// Same for the GLSL path (naga's GLSL front end and the argument-order check).
#[test]
fn glsl_mutations_are_detected() {
    let src = read_shader("sh_transfer.glsl");
    let swapped = src.replacen(
        "env[4] * t2.x + env[5] * t2.y",
        "env[4] * t2.y + env[5] * t2.x",
        1,
    );
    assert_ne!(swapped, src);
    let glsl = es300_to_vulkan_glsl(&swapped);
    let opts = naga::front::glsl::Options::from(naga::ShaderStage::Vertex);
    let m = naga::front::glsl::Frontend::default()
        .parse(&opts, &glsl)
        .expect("mutated GLSL parses");
    let terms = terms_of(&m, "shRadianceTexcoord3");
    let r = std::panic::catch_unwind(|| assert_spec_mapping(&terms, Packing::Texcoord, "mutant"));
    assert!(r.is_err(), "swapped components must fail the mapping check");

    let reordered = src.replacen(
        "uSHEnv, uSHLights, aSH0, aSH1,",
        "uSHEnv, uSHLights, aSH1, aSH0,",
        1,
    );
    assert_ne!(reordered, src);
    let glsl = es300_to_vulkan_glsl(&reordered);
    let m = naga::front::glsl::Frontend::default()
        .parse(&opts, &glsl)
        .expect("mutated GLSL parses");
    assert_ne!(
        call_argument_names(&m, "shRadianceTexcoord3"),
        vec![vec![
            "uSHEnv",
            "uSHLights",
            "aSH0",
            "aSH1",
            "aSH2",
            "aSH3",
            "aSH4"
        ]]
    );
}

/// The GLSL file as shipped (no translation) is valid GLSL ES 3.00 for Khronos' reference
/// compiler, in both packing variants. Skipped when glslangValidator is not installed.
#[test]
fn glsl_is_valid_es300_for_glslang() {
    let src = read_shader("sh_transfer.glsl");
    let with = |defines: &str| {
        src.replacen(
            "#version 300 es\n",
            &format!("#version 300 es\n{defines}"),
            1,
        )
    };
    for (what, text) in [
        ("texcoord", src.clone()),
        ("custom", with("#define SH_PACKING_CUSTOM\n")),
        ("custom RGB", with("#define SH_CHANNELS_RGB\n")),
        ("texcoord quantized", with("#define SH_QUANTIZED\n")),
        (
            "custom quantized",
            with("#define SH_QUANTIZED\n#define SH_PACKING_CUSTOM\n"),
        ),
        (
            "custom RGB quantized",
            with("#define SH_QUANTIZED\n#define SH_CHANNELS_RGB\n"),
        ),
    ] {
        let Some(result) = glslang_vert(&text) else {
            return;
        };
        if let Err(log) = result {
            panic!("glslangValidator rejects the {what} variant:\n{log}");
        }
    }
}

/// `glslangValidator` on `text` as a vertex shader: `Err(its output)` when it rejects it, `None`
/// (with a skip message) when it is not installed.
fn glslang_vert(text: &str) -> Option<Result<(), String>> {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let child = Command::new("glslangValidator")
        .args(["--stdin", "-S", "vert"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    let mut child = match child {
        Ok(c) => c,
        Err(e) => {
            common::skip_or_fail(&format!("glslangValidator not available ({e})"));
            return None;
        }
    };
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(text.as_bytes())
        .expect("write shader");
    let out = child.wait_with_output().expect("glslangValidator runs");
    Some(if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ))
    })
}

// ---------------------------------------------------------------------------------------------
// sh_lights.* and sh_rotate.*: closed-form lights and run-time rotation (function libraries).

const LIBRARIES: [&str; 2] = ["sh_lights", "sh_rotate"];

/// A vertex shader around the GLSL libraries that calls every function (GLSL ES 3.00 for
/// glslangValidator when `es`, Vulkan GLSL 4.50 for naga otherwise).
fn glsl_library_harness(es: bool) -> String {
    let (head, io) = if es {
        (
            "#version 300 es\nprecision highp float;\n",
            "in vec3 aDir;\nin vec4 aParams;\nout vec3 vOut;\n",
        )
    } else {
        (
            "#version 450\n",
            "layout(location = 0) in vec3 aDir;\nlayout(location = 1) in vec4 aParams;\nlayout(location = 0) out vec3 vOut;\n",
        )
    };
    let mut src = String::from(head);
    for lib in LIBRARIES {
        src.push_str(&read_shader(&format!("{lib}.glsl")));
        src.push('\n');
    }
    src.push_str(io);
    src.push_str(
        "void main() {
    vec3 sh[9];
    for (int i = 0; i < 9; i++) { sh[i] = vec3(0.0); }
    shAddDirectional3(sh, aDir, vec3(1.0, 0.5, 0.25));
    shAddCone3(sh, aDir.yzx, aParams.x, vec3(2.0));
    shAddSpot3(sh, aDir.zxy, aParams.x, aParams.y, vec3(1.0));
    shAddSphere3(sh, -aDir, aParams.z, aParams.w, vec3(3.0));
    mat3 R = mat3(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    shRotate3(R, sh);
    vec3 s = vec3(0.0);
    for (int i = 0; i < 9; i++) { s += sh[i]; }
    vOut = s;
    gl_Position = vec4(aDir, 1.0);
}
",
    );
    src
}

#[test]
fn light_and_rotation_libraries_validate_with_naga() {
    for lib in LIBRARIES {
        let src = read_shader(&format!("{lib}.wgsl"));
        let module = naga::front::wgsl::parse_str(&src)
            .unwrap_or_else(|e| panic!("{lib}.wgsl: {}", e.emit_to_string(&src)));
        validate(&module, &format!("{lib}.wgsl"));
    }
    let src = glsl_library_harness(false);
    let module = naga::front::glsl::Frontend::default()
        .parse(
            &naga::front::glsl::Options::from(naga::ShaderStage::Vertex),
            &src,
        )
        .unwrap_or_else(|e| panic!("GLSL libraries: {}", e.emit_to_string(&src)));
    validate(&module, "GLSL libraries");
    for name in [
        "shAddDirectional3",
        "shAddCone3",
        "shAddSpot3",
        "shAddSphere3",
        "shRotate3",
    ] {
        assert!(
            module
                .functions
                .iter()
                .any(|(_, f)| f.name.as_deref() == Some(name)),
            "{name} missing"
        );
    }
}

#[test]
fn light_and_rotation_libraries_are_valid_es300_for_glslang() {
    if let Some(Err(log)) = glslang_vert(&glsl_library_harness(true)) {
        panic!("glslangValidator rejects the light/rotation libraries:\n{log}");
    }
}

/// Line-by-line f32 transliterations of sh_lights.glsl / sh_lights.wgsl (same statement order;
/// GLSL mat3/vec3 ↔ glam Mat3/Vec3, both column-major). Index loops are kept as the shaders
/// write them.
#[allow(clippy::needless_range_loop)]
mod mirror {
    use glam::{Mat3, Vec3};

    pub const CONSTANTS: [&str; 7] = [
        "0.28209479177387814",
        "0.4886025119029199",
        "1.0925484305920792",
        "0.31539156525252005",
        "0.5462742152960396",
        "6.283185307179586",
        "3.141592653589793",
    ];

    pub fn sh_basis3(d: Vec3) -> [f32; 9] {
        [
            0.282_094_8,
            -0.488_602_5 * d.x,
            0.488_602_5 * d.y,
            -0.488_602_5 * d.z,
            1.092_548_4 * d.x * d.z,
            -1.092_548_4 * d.x * d.y,
            0.315_391_57 * (3.0 * d.y * d.y - 1.0),
            -1.092_548_4 * d.y * d.z,
            0.546_274_2 * (d.z * d.z - d.x * d.x),
        ]
    }

    pub fn sh_add_zonal3(sh: &mut [Vec3; 9], dir: Vec3, zk: Vec3, rgb: Vec3) {
        let y = sh_basis3(dir.normalize());
        sh[0] += (zk.x * y[0]) * rgb;
        sh[1] += (zk.y * y[1]) * rgb;
        sh[2] += (zk.y * y[2]) * rgb;
        sh[3] += (zk.y * y[3]) * rgb;
        sh[4] += (zk.z * y[4]) * rgb;
        sh[5] += (zk.z * y[5]) * rgb;
        sh[6] += (zk.z * y[6]) * rgb;
        sh[7] += (zk.z * y[7]) * rgb;
        sh[8] += (zk.z * y[8]) * rgb;
    }

    pub fn sh_cap_zonal3(cos_a: f32, sin_a: f32) -> Vec3 {
        let s2 = sin_a * sin_a;
        let i0 = if cos_a >= 0.0 {
            s2 / (1.0 + cos_a)
        } else {
            1.0 - cos_a
        };
        std::f32::consts::TAU * Vec3::new(i0, 0.5 * s2, 0.5 * cos_a * s2)
    }

    pub fn sh_add_directional3(sh: &mut [Vec3; 9], dir: Vec3, irradiance: Vec3) {
        let y = sh_basis3(dir.normalize());
        for i in 0..9 {
            sh[i] += y[i] * irradiance;
        }
    }

    pub fn sh_add_cone3(sh: &mut [Vec3; 9], dir: Vec3, half_angle: f32, radiance: Vec3) {
        let a = half_angle.clamp(0.0, std::f32::consts::PI);
        sh_add_zonal3(sh, dir, sh_cap_zonal3(a.cos(), a.sin()), radiance);
    }

    pub fn sh_add_spot3(sh: &mut [Vec3; 9], dir: Vec3, inner: f32, outer: f32, radiance: Vec3) {
        let lo = inner.min(outer).clamp(0.0, std::f32::consts::PI);
        let hi = inner.max(outer).clamp(0.0, std::f32::consts::PI);
        let mut zk = sh_cap_zonal3(lo.cos(), lo.sin());
        let ci = lo.cos();
        let co = hi.cos();
        let w = ci - co;
        if w > 0.0 {
            let e0 = 0.5;
            let e1 = 0.5 * co + 0.35 * w;
            let e2 = 0.5 * (3.0 * (0.5 * co * co + 0.7 * co * w + (4.0 / 15.0) * w * w) - 0.5);
            zk += std::f32::consts::TAU * w * Vec3::new(e0, e1, e2);
        }
        sh_add_zonal3(sh, dir, zk, radiance);
    }

    pub fn sh_add_sphere3(sh: &mut [Vec3; 9], dir: Vec3, dist: f32, radius: f32, radiance: Vec3) {
        let mut sin_a = 0.0;
        let mut cos_a = -1.0;
        if dist > radius {
            sin_a = radius / dist;
            cos_a = (1.0 - sin_a * sin_a).max(0.0).sqrt();
        }
        sh_add_zonal3(sh, dir, sh_cap_zonal3(cos_a, sin_a), radiance);
    }

    /// sh_rotate.glsl `shRotateBand2`.
    pub fn sh_rotate_band2(r: Mat3, c: &mut [f32; 5]) {
        let c2 = 1.092_548_4_f32;
        let c3 = 0.315_391_57_f32;
        let c4 = 0.546_274_2_f32;
        let qxx = -c3 * c[2] - c4 * c[4];
        let qyy = 2.0 * c3 * c[2];
        let qzz = -c3 * c[2] + c4 * c[4];
        let qxz = 0.5 * c2 * c[0];
        let qxy = -0.5 * c2 * c[1];
        let qyz = -0.5 * c2 * c[3];
        let q = Mat3::from_cols_array(&[qxx, qxy, qxz, qxy, qyy, qyz, qxz, qyz, qzz]);
        let p = r * q * r.transpose();
        c[0] = 2.0 * p.col(2)[0] / c2;
        c[1] = -2.0 * p.col(1)[0] / c2;
        c[2] = p.col(1)[1] / (2.0 * c3);
        c[3] = -2.0 * p.col(2)[1] / c2;
        c[4] = (p.col(2)[2] - p.col(0)[0]) / (2.0 * c4);
    }

    /// sh_rotate.glsl `shRotate3`.
    pub fn sh_rotate3(r: Mat3, sh: &mut [Vec3; 9]) {
        let v = Mat3::from_cols(-sh[1], sh[2], -sh[3]) * r.transpose();
        sh[1] = -v.col(0);
        sh[2] = v.col(1);
        sh[3] = -v.col(2);
        for ch in 0..3 {
            let mut c = [0.0_f32; 5];
            for k in 0..5 {
                c[k] = sh[4 + k][ch];
            }
            sh_rotate_band2(r, &mut c);
            for k in 0..5 {
                sh[4 + k][ch] = c[k];
            }
        }
    }
}

struct Lcg(u64);
impl Lcg {
    fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn dir(&mut self) -> DVec3 {
        loop {
            let v = DVec3::new(
                2.0 * self.unit() - 1.0,
                2.0 * self.unit() - 1.0,
                2.0 * self.unit() - 1.0,
            );
            let l = v.length();
            if l > 0.1 && l <= 1.0 {
                return v / l;
            }
        }
    }
}

fn max_error(a: &[glam::Vec3; 9], b: &[[f64; 3]]) -> f64 {
    let mut worst = 0.0_f64;
    for (x, y) in a.iter().zip(b) {
        for ch in 0..3 {
            let e = (f64::from(x[ch]) - y[ch]).abs() / (1.0 + y[ch].abs());
            worst = worst.max(e);
        }
    }
    worst
}

#[test]
fn light_shaders_match_the_library_closed_forms() {
    use glam::Vec3;
    use shbake::math::lights;
    for lib in ["sh_lights.glsl", "sh_lights.wgsl"] {
        let text = read_shader(lib);
        for c in &mirror::CONSTANTS[..6] {
            assert!(text.contains(c), "{lib} lacks the mirror's constant {c}");
        }
    }
    let mut rng = Lcg(17);
    let mut worst = [0.0_f64; 4];
    for _ in 0..500 {
        let d = rng.dir();
        let rgb = [rng.unit() * 3.0, rng.unit(), rng.unit() * 0.5];
        let (df, rgbf) = (
            d.as_vec3(),
            Vec3::new(rgb[0] as f32, rgb[1] as f32, rgb[2] as f32),
        );
        // Unnormalised directions are allowed: the shader normalises.
        let scaled = df * (0.5 + rng.unit() as f32 * 3.0);

        let mut sh = [Vec3::ZERO; 9];
        mirror::sh_add_directional3(&mut sh, scaled, rgbf);
        worst[0] = worst[0].max(max_error(&sh, &lights::directional(d, rgb, 3)));

        let a = rng.unit() * std::f64::consts::PI;
        let mut sh = [Vec3::ZERO; 9];
        mirror::sh_add_cone3(&mut sh, scaled, a as f32, rgbf);
        worst[1] = worst[1].max(max_error(&sh, &lights::cone(d, a, rgb, 3)));

        let (i, o) = (rng.unit() * 1.5, rng.unit() * 3.0);
        let mut sh = [Vec3::ZERO; 9];
        mirror::sh_add_spot3(&mut sh, scaled, i as f32, o as f32, rgbf);
        worst[2] = worst[2].max(max_error(&sh, &lights::spot(d, i, o, rgb, 3)));

        let (dist, radius) = (0.2 + rng.unit() * 10.0, rng.unit() * 2.0);
        let mut sh = [Vec3::ZERO; 9];
        mirror::sh_add_sphere3(&mut sh, scaled, dist as f32, radius as f32, rgbf);
        worst[3] = worst[3].max(max_error(&sh, &lights::spherical(d, dist, radius, rgb, 3)));
    }
    // A sun-sized cone (0.27°) keeps its precision: no 1 − cos α cancellation.
    let sun = 0.0047_f64;
    let mut sh = [Vec3::ZERO; 9];
    mirror::sh_add_cone3(&mut sh, Vec3::Y, sun as f32, Vec3::ONE);
    let exact = lights::cone(DVec3::Y, sun, [1.0; 3], 3);
    let rel = (f64::from(sh[0].x) - exact[0][0]).abs() / exact[0][0];
    eprintln!(
        "shader lights vs src/math/lights.rs, max error (relative to 1 + |c|): directional {:.1e}, cone {:.1e}, spot {:.1e}, sphere {:.1e}; sun-sized cone DC relative error {rel:.1e}",
        worst[0], worst[1], worst[2], worst[3]
    );
    assert!(worst.iter().all(|&w| w < 1e-5), "{worst:?}");
    assert!(rel < 1e-5, "{rel}");
}

#[test]
fn rotation_shader_matches_the_library_rotation() {
    use glam::{DQuat, Mat3, Vec3};
    for lib in ["sh_rotate.glsl", "sh_rotate.wgsl"] {
        let text = read_shader(lib);
        for c in &mirror::CONSTANTS[1..5] {
            if *c != "0.4886025119029199" {
                assert!(text.contains(c), "{lib} lacks the mirror's constant {c}");
            }
        }
    }
    let mut rng = Lcg(23);
    let mut worst = 0.0_f64;
    for _ in 0..500 {
        let axis = rng.dir();
        let q = DQuat::from_axis_angle(axis, (rng.unit() * 2.0 - 1.0) * std::f64::consts::PI);
        let coeffs: Vec<[f64; 3]> = (0..9)
            .map(|_| {
                [
                    rng.unit() * 2.0 - 1.0,
                    rng.unit() * 2.0 - 1.0,
                    rng.unit() * 2.0 - 1.0,
                ]
            })
            .collect();
        let mut sh = [Vec3::ZERO; 9];
        for (s, c) in sh.iter_mut().zip(&coeffs) {
            *s = Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32);
        }
        let r = Mat3::from_quat(q.as_quat());
        mirror::sh_rotate3(r, &mut sh);
        let want = shbake::math::rotate::rotate(&coeffs, q);
        worst = worst.max(max_error(&sh, &want));
    }
    eprintln!("shader rotation vs src/math/rotate.rs: max error {worst:.1e}");
    assert!(worst < 1e-5, "{worst}");
    // Rotating a directional light's coefficients equals projecting the rotated light.
    let q = DQuat::from_rotation_y(0.7) * DQuat::from_rotation_x(-0.4);
    let d = DVec3::new(0.3, 0.8, -0.5).normalize();
    let mut sh = [Vec3::ZERO; 9];
    mirror::sh_add_directional3(&mut sh, d.as_vec3(), Vec3::ONE);
    mirror::sh_rotate3(Mat3::from_quat(q.as_quat()), &mut sh);
    let mut direct = [Vec3::ZERO; 9];
    mirror::sh_add_directional3(&mut direct, (q * d).as_vec3(), Vec3::ONE);
    for (a, b) in sh.iter().zip(&direct) {
        assert!((*a - *b).abs().max_element() < 1e-5, "{a} vs {b}");
    }
}
