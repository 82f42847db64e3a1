//! The reference shader snippets of spec/EXT_sh_radiance_transfer/shaders parse and validate with
//! naga, compute exactly Σ L_i g_i (spec eq. 9) and unpack coefficients by the packing rule
//! (spec eq. 10): coefficient i is component i mod c of attributes[i / c]. The RGB variants
//! ("channels": 3, spec eq. 13) compute Σ L_i ⊙ (g_3i, g_3i+1, g_3i+2), value k = 3i + c being
//! component k mod c of attributes[k / c].
//!
//! The coefficient → (attribute, component) mapping is read from naga's IR of each function (the
//! returned expression must be a sum of products `env[i] * attribute_k.component`), so a swapped
//! component or index in a snippet fails here. The Rust mirror then evaluates exactly those terms
//! on attributes packed by the spec rule and is compared with the direct sum.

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
        binding, 6,
        "expected six uniforms (matrix, uSHEnv, and the SH_QUANTIZED scale/offset pairs)"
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

/// One product `env[coeff] * argument_{attr + 1}[component]` of a snippet's sum; `channel` is
/// `None` when the scalar multiplies all of env[coeff] (mono transfer), `Some(c)` when it is
/// component c of a `vec3(…)` multiplied component-wise with env[coeff] (RGB transfer).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct Term {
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

/// Decomposes `h` as a sum of products; argument 0 is the environment array, arguments 1.. the
/// packed attributes.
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
            let (env, coeff) = constant_access(f, left).unwrap_or_else(|| {
                panic!("left factor is not env[const]: {:?}", f.expressions[left])
            });
            assert_eq!(
                argument_index(f, env),
                Some(0),
                "left factor must index argument 0 (env)"
            );
            let right = unsplat(right);
            let attr_component = |h: Handle<Expression>| {
                let (attr, component) = constant_access(f, h)
                    .unwrap_or_else(|| panic!("factor is not t.c: {:?}", f.expressions[h]));
                let attr = argument_index(f, attr)
                    .and_then(|a| a.checked_sub(1))
                    .expect("factor must be a component of an attribute argument");
                (attr, component)
            };
            if let Expression::Compose { ref components, .. } = f.expressions[right] {
                assert_eq!(components.len(), 3, "vec3(…) of one value per channel");
                for (c, &h) in components.iter().enumerate() {
                    let (attr, component) = attr_component(h);
                    out.push(Term {
                        coeff,
                        channel: Some(c),
                        attr,
                        component,
                    });
                }
            } else {
                let (attr, component) = attr_component(right);
                out.push(Term {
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

/// Asserts the terms are exactly {env[i] · attributes[i / c][i mod c]} for i < n², each once.
fn assert_spec_mapping(terms: &[Term], packing: Packing, what: &str) {
    let c = packing.components();
    let mut got = terms.to_vec();
    got.sort();
    let want: Vec<Term> = (0..N)
        .map(|i| Term {
            coeff: i,
            channel: None,
            attr: i / c,
            component: i % c,
        })
        .collect();
    assert_eq!(
        got, want,
        "{what}: coefficient → attribute mapping differs from the spec"
    );
}

/// Asserts the terms are exactly {env[i]_c · attributes[k / c][k mod c]}, k = 3i + ch, for i < n²
/// and ch < 3, each once (spec eq. 13 with eq. 10 applied to k).
fn assert_spec_mapping_rgb(terms: &[Term], packing: Packing, what: &str) {
    let c = packing.components();
    let mut got = terms.to_vec();
    got.sort();
    let want: Vec<Term> = (0..N)
        .flat_map(|i| {
            (0..3).map(move |ch| Term {
                coeff: i,
                channel: Some(ch),
                attr: (3 * i + ch) / c,
                component: (3 * i + ch) % c,
            })
        })
        .collect();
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

/// The snippet's arithmetic in Rust: Σ over the extracted terms of env[i] · attrs[k][c], in f32.
fn mirror(terms: &[Term], env: &[[f32; 3]], attrs: &[Vec<f32>]) -> [f32; 3] {
    let mut r = [0.0_f32; 3];
    for t in terms {
        let g = attrs[t.attr][t.component];
        for ch in 0..3 {
            if t.channel.is_none_or(|c| c == ch) {
                r[ch] += env[t.coeff][ch] * g;
            }
        }
    }
    r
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

/// Runs the mirror of `terms` on every test normal and compares with the direct Σ L_i g_i.
fn check_numerics(terms: &[Term], packing: Packing, what: &str) -> f64 {
    let basis = Basis::new(BANDS);
    let env = test_env();
    let env32: Vec<[f32; 3]> = env
        .iter()
        .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32])
        .collect();
    let mut g = vec![0.0; N];
    let mut max_err = 0.0_f64;
    for n in test_normals() {
        unshadowed_transfer(&basis, n, &mut g);
        let direct: Vec<f64> = (0..3)
            .map(|ch| (0..N).map(|i| env[i][ch] * g[i]).sum())
            .collect();
        let shaded = mirror(terms, &env32, &pack(&g, packing));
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
/// (value 3i + c), and the mirror is compared with Σ_i L_i,c g_i,c (spec eq. 13).
fn check_numerics_rgb(terms: &[Term], packing: Packing, what: &str) -> f64 {
    let basis = Basis::new(BANDS);
    let env = test_env();
    let env32: Vec<[f32; 3]> = env
        .iter()
        .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32])
        .collect();
    let normals = test_normals();
    let mut per_channel = vec![vec![0.0; N]; 3];
    let mut max_err = 0.0_f64;
    for k in 0..normals.len() {
        for (ch, g) in per_channel.iter_mut().enumerate() {
            unshadowed_transfer(&basis, normals[(k + ch) % normals.len()], g);
            g.iter_mut().for_each(|v| *v *= 1.0 - 0.3 * ch as f64);
        }
        let interleaved: Vec<f64> = (0..3 * N).map(|v| per_channel[v % 3][v / 3]).collect();
        let shaded = mirror(terms, &env32, &pack(&interleaved, packing));
        for ch in 0..3 {
            let direct: f64 = (0..N).map(|i| env[i][ch] * per_channel[ch][i]).sum();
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
        vec![vec!["uSHEnv", "aSH0", "aSH1", "aSH2", "aSH3", "aSH4"]],
        "main must pass the environment and attributes[0..5] in order"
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
        vec![vec!["uSHEnv", "aSHc0", "aSHc1", "aSHc2"]],
        "main must pass the environment and attributes[0..3] in order"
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
            "uSHEnv", "aSHc0", "aSHc1", "aSHc2", "aSHc3", "aSHc4", "aSHc5", "aSHc6"
        ]],
        "main must pass the environment and attributes[0..7] in order"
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
            vec!["env", "shc0", "shc1", "shc2", "shc3", "shc4", "shc5", "shc6"]
                .into_iter()
                .map(String::from)
                .collect::<Vec<_>>(),
            quantized_args("env", "sh_dequantize4", "shc", "scale", "offset", "", 7),
        ],
        "sh_radiance_custom3_rgb call arguments (plain and quantized entry points)"
    );
    let err = check_numerics_rgb(&terms, Packing::Custom, "sh_radiance_custom3_rgb");
    eprintln!("WGSL sh_radiance_custom3_rgb: max |shader − direct| = {err:.3e}");
    for (func, packing, args, quantized) in [
        (
            "sh_radiance_texcoord3",
            Packing::Texcoord,
            vec!["env", "sh0", "sh1", "sh2", "sh3", "sh4"],
            quantized_args("env", "sh_dequantize2", "sh", "scale", "offset", ".xy", 5),
        ),
        (
            "sh_radiance_custom3",
            Packing::Custom,
            vec!["env", "shc0", "shc1", "shc2"],
            quantized_args("env", "sh_dequantize4", "shc", "scale", "offset", "", 3),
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

/// The expected arguments of a quantized call: the environment, then attribute k dequantized
/// with element k of the scale and offset arrays (spec eq. 15).
fn quantized_args(
    env: &str,
    dequantize: &str,
    attr: &str,
    scale: &str,
    offset: &str,
    swizzle: &str,
    count: usize,
) -> Vec<String> {
    std::iter::once(env.to_string())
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

/// Σ L_i g_i through the snippet's terms on attributes dequantized as offset + scale·q (what the
/// SH_QUANTIZED path computes), against the direct sum on the unquantized g: within the u16
/// rounding bound Σ_i |L_i| scale_i / (2·65535).
fn check_quantized_numerics(terms: &[Term], packing: Packing, what: &str) {
    let basis = Basis::new(BANDS);
    let env = test_env();
    let env32: Vec<[f32; 3]> = env
        .iter()
        .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32])
        .collect();
    let normals = test_normals();
    let mut all = Vec::new();
    for &n in &normals {
        let mut g = vec![0.0; N];
        unshadowed_transfer(&basis, n, &mut g);
        all.extend(g.iter().map(|&x| x as f32));
    }
    let q = shbake::pack::quantization(&all, normals.len(), N, shbake::pack::Storage::U16)
        .unwrap()
        .unwrap();
    let stored = q.quantize(&all);
    for (v, g) in all.chunks_exact(N).enumerate() {
        let deq: Vec<f64> = (0..N)
            .map(|i| q.offset[i] + q.scale[i] * f64::from(stored[v * N + i]) / 65535.0)
            .collect();
        let shaded = mirror(terms, &env32, &pack(&deq, packing));
        for ch in 0..3 {
            let direct: f64 = (0..N).map(|i| env[i][ch] * f64::from(g[i])).sum();
            let bound: f64 = (0..N)
                .map(|i| env[i][ch].abs() * q.scale[i] / (2.0 * 65535.0))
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
                "uSHEnv",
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
                "uSHEnv",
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
                "uSHEnv",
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
            "uSHEnv",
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

    let reordered = src.replacen("uSHEnv, aSH0, aSH1,", "uSHEnv, aSH1, aSH0,", 1);
    assert_ne!(reordered, src);
    let glsl = es300_to_vulkan_glsl(&reordered);
    let m = naga::front::glsl::Frontend::default()
        .parse(&opts, &glsl)
        .expect("mutated GLSL parses");
    assert_ne!(
        call_argument_names(&m, "shRadianceTexcoord3"),
        vec![vec!["uSHEnv", "aSH0", "aSH1", "aSH2", "aSH3", "aSH4"]]
    );
}

/// The GLSL file as shipped (no translation) is valid GLSL ES 3.00 for Khronos' reference
/// compiler, in both packing variants. Skipped when glslangValidator is not installed.
#[test]
fn glsl_is_valid_es300_for_glslang() {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let src = read_shader("sh_transfer.glsl");
    let custom = src.replacen(
        "#version 300 es\n",
        "#version 300 es\n#define SH_PACKING_CUSTOM\n",
        1,
    );
    let rgb = src.replacen(
        "#version 300 es\n",
        "#version 300 es\n#define SH_CHANNELS_RGB\n",
        1,
    );
    let with = |defines: &str| {
        src.replacen(
            "#version 300 es\n",
            &format!("#version 300 es\n{defines}"),
            1,
        )
    };
    for (what, text) in [
        ("texcoord", src.clone()),
        ("custom", custom),
        ("custom RGB", rgb),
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
        let child = Command::new("glslangValidator")
            .args(["--stdin", "-S", "vert"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn();
        let mut child = match child {
            Ok(c) => c,
            Err(e) => {
                eprintln!("skipping: glslangValidator not available ({e})");
                return;
            }
        };
        child
            .stdin
            .take()
            .expect("stdin")
            .write_all(text.as_bytes())
            .expect("write shader");
        let out = child.wait_with_output().expect("glslangValidator runs");
        assert!(
            out.status.success(),
            "glslangValidator rejects the {what} variant:\n{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
}
