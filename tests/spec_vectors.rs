//! Keeps spec/EXT_sh_radiance_transfer honest against the library:
//! * the basis table (README and basis-table.json) against `shbake::math::sh::Basis`;
//! * the JSON schemas against the serde types of `shbake::extension`;
//! * the README's JSON example against both;
//! * test-vectors.json and its tetrahedron asset against `unshadowed_transfer` (tolerance 1e-6).

use base64::Engine as _;
use glam::DVec3;
use serde_json::{json, Value};
use shbake::extension::{self, Environment, Named, Primitive, Root};
use shbake::math::sequence::PointSet;
use shbake::math::sequence::Rng;
use shbake::math::sh::{index, unshadowed_transfer, Basis};
use shbake::math::window::WindowKind;
use shbake::pack::Packing;
use shbake::transfer::{Importance, TransferKind};
use std::collections::BTreeSet;
use std::path::PathBuf;

fn spec_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("spec/EXT_sh_radiance_transfer")
}

fn read(rel: &str) -> String {
    let p = spec_dir().join(rel);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn read_json(rel: &str) -> Value {
    serde_json::from_str(&read(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn vec3(v: &Value) -> DVec3 {
    let a = v.as_array().expect("array of 3");
    assert_eq!(a.len(), 3);
    DVec3::new(f(&a[0]), f(&a[1]), f(&a[2]))
}

/// Unit directions: the 6 axis directions, 8 diagonals, and 200 pseudo-random ones.
fn directions() -> Vec<DVec3> {
    let mut d = vec![
        DVec3::X,
        -DVec3::X,
        DVec3::Y,
        -DVec3::Y,
        DVec3::Z,
        -DVec3::Z,
    ];
    for s in 0..8 {
        let sign = |b: i32| if s & b != 0 { -1.0 } else { 1.0 };
        d.push(DVec3::new(sign(1), sign(2), sign(4)).normalize());
    }
    let mut rng = Rng::for_element(7, 0);
    while d.len() < 214 {
        let v = DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 2.0 - 1.0;
        let len = v.length();
        if (0.1..=1.0).contains(&len) {
            d.push(v / len);
        }
    }
    d
}

// ---------------------------------------------------------------------------------------------
// A tiny evaluator for the README's formula notation: numbers, X Y Z, π, ½, ¼, √, ², ³, + − / ·,
// parentheses and multiplication by juxtaposition.

#[derive(Debug, Clone, Copy, PartialEq)]
enum Tok {
    Num(f64),
    Var(usize),
    Sqrt,
    Pow(i32),
    Open,
    Close,
    Plus,
    Minus,
    Div,
    Mul,
}

fn tokenize(s: &str) -> Vec<Tok> {
    let mut out = Vec::new();
    let chars: Vec<char> = s.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        i += 1;
        let t = match c {
            ' ' => continue,
            '0'..='9' | '.' => {
                let start = i - 1;
                while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                    i += 1;
                }
                let text: String = chars[start..i].iter().collect();
                Tok::Num(
                    text.parse()
                        .unwrap_or_else(|_| panic!("number {text} in {s}")),
                )
            }
            'X' => Tok::Var(0),
            'Y' => Tok::Var(1),
            'Z' => Tok::Var(2),
            'π' => Tok::Num(std::f64::consts::PI),
            '½' => Tok::Num(0.5),
            '¼' => Tok::Num(0.25),
            '√' => Tok::Sqrt,
            '²' => Tok::Pow(2),
            '³' => Tok::Pow(3),
            '(' => Tok::Open,
            ')' => Tok::Close,
            '+' => Tok::Plus,
            '−' | '-' => Tok::Minus,
            '/' => Tok::Div,
            '·' | '*' => Tok::Mul,
            _ => panic!("unexpected {c:?} in formula {s:?}"),
        };
        out.push(t);
    }
    out
}

struct Eval<'a> {
    toks: &'a [Tok],
    pos: usize,
    xyz: [f64; 3],
}

impl Eval<'_> {
    fn peek(&self) -> Option<Tok> {
        self.toks.get(self.pos).copied()
    }
    fn next(&mut self) -> Option<Tok> {
        let t = self.peek();
        self.pos += 1;
        t
    }
    fn expr(&mut self) -> f64 {
        let mut sign = 1.0;
        if self.peek() == Some(Tok::Minus) {
            self.pos += 1;
            sign = -1.0;
        } else if self.peek() == Some(Tok::Plus) {
            self.pos += 1;
        }
        let mut v = sign * self.term();
        loop {
            match self.peek() {
                Some(Tok::Plus) => {
                    self.pos += 1;
                    v += self.term();
                }
                Some(Tok::Minus) => {
                    self.pos += 1;
                    v -= self.term();
                }
                _ => return v,
            }
        }
    }
    fn term(&mut self) -> f64 {
        let mut v = self.power();
        loop {
            match self.peek() {
                Some(Tok::Div) => {
                    self.pos += 1;
                    v /= self.power();
                }
                Some(Tok::Mul) => {
                    self.pos += 1;
                    v *= self.power();
                }
                Some(Tok::Num(_) | Tok::Var(_) | Tok::Open | Tok::Sqrt) => v *= self.power(),
                _ => return v,
            }
        }
    }
    fn power(&mut self) -> f64 {
        let mut v = self.primary();
        while let Some(Tok::Pow(p)) = self.peek() {
            self.pos += 1;
            v = v.powi(p);
        }
        v
    }
    fn primary(&mut self) -> f64 {
        match self.next() {
            Some(Tok::Num(n)) => n,
            Some(Tok::Var(k)) => self.xyz[k],
            Some(Tok::Sqrt) => self.primary().sqrt(),
            Some(Tok::Open) => {
                let v = self.expr();
                assert_eq!(self.next(), Some(Tok::Close), "unbalanced parentheses");
                v
            }
            t => panic!("unexpected token {t:?}"),
        }
    }
}

fn eval_formula(s: &str, d: DVec3) -> f64 {
    let toks = tokenize(s);
    let mut e = Eval {
        toks: &toks,
        pos: 0,
        xyz: [d.x, d.y, d.z],
    };
    let v = e.expr();
    assert_eq!(e.pos, toks.len(), "trailing tokens in {s:?}");
    v
}

#[test]
fn formula_evaluator_is_not_vacuous() {
    let d = DVec3::new(0.2, 0.3, -0.5);
    assert!(
        (eval_formula("−0.5 X (3Z² − X²)", d) - (-0.5 * 0.2 * (3.0 * 0.25 - 0.04))).abs() < 1e-15
    );
    assert!((eval_formula("1/(2√π)", d) - 0.5 / std::f64::consts::PI.sqrt()).abs() < 1e-15);
    assert!(
        (eval_formula("¼√(35/(2π))", d) - 0.25 * (35.0 / (2.0 * std::f64::consts::PI)).sqrt())
            .abs()
            < 1e-15
    );
}

// ---------------------------------------------------------------------------------------------
// Basis table.

struct Row {
    index: usize,
    l: usize,
    m: i64,
    norm_expr: String,
    norm: f64,
    terms: Vec<[i64; 4]>,
    polynomial: String,
}

fn basis_rows() -> Vec<Row> {
    let doc = read_json("basis-table.json");
    assert_eq!(doc["basis"], extension::BASIS);
    doc["functions"]
        .as_array()
        .expect("functions")
        .iter()
        .map(|r| Row {
            index: r["index"].as_u64().expect("index") as usize,
            l: r["l"].as_u64().expect("l") as usize,
            m: r["m"].as_i64().expect("m"),
            norm_expr: r["normalizationExpression"]
                .as_str()
                .expect("expr")
                .to_string(),
            norm: f(&r["normalization"]),
            terms: r["terms"]
                .as_array()
                .expect("terms")
                .iter()
                .map(|t| {
                    let t: Vec<i64> = t
                        .as_array()
                        .expect("term")
                        .iter()
                        .map(|x| x.as_i64().expect("int"))
                        .collect();
                    [t[0], t[1], t[2], t[3]]
                })
                .collect(),
            polynomial: r["polynomial"].as_str().expect("polynomial").to_string(),
        })
        .collect()
}

#[test]
fn basis_table_json_matches_the_library() {
    let rows = basis_rows();
    assert_eq!(rows.len(), 16);
    let basis = Basis::new(4);
    let mut max_err = 0.0_f64;
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.index, k, "rows in index order");
        assert_eq!(index(r.l, r.m), r.index, "index = l(l+1)+m");
        // The closed-form normalisation evaluates to the stored number.
        let ne = eval_formula(&r.norm_expr, DVec3::ZERO);
        assert!(
            (ne - r.norm).abs() < 1e-15,
            "row {k}: {} = {ne} ≠ {}",
            r.norm_expr,
            r.norm
        );
    }
    for d in directions() {
        let y = basis.eval_vec(d);
        for r in &rows {
            let p: f64 = r
                .terms
                .iter()
                .map(|t| {
                    t[0] as f64
                        * d.x.powi(t[1] as i32)
                        * d.y.powi(t[2] as i32)
                        * d.z.powi(t[3] as i32)
                })
                .sum();
            let err = (r.norm * p - y[r.index]).abs();
            max_err = max_err.max(err);
            assert!(
                err < 1e-12,
                "row {} at {d:?}: table {} vs library {}",
                r.index,
                r.norm * p,
                y[r.index]
            );
        }
    }
    eprintln!("basis-table.json: max |table − library| = {max_err:.3e}");
}

/// Every row of README's "Basis functions" table equals basis-table.json's row, and its rounded
/// polynomial evaluates to the library's basis function (6-decimal constants: tolerance 1e-5).
#[test]
fn readme_basis_table_matches_json_and_library() {
    let readme = read("README.md");
    let section = readme
        .split("### Basis functions")
        .nth(1)
        .expect("README has a 'Basis functions' section");
    let table: Vec<Vec<String>> = section
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect();
    assert_eq!(table[0], ["i", "l", "m", "y_i(X, Y, Z)", "normalisation"]);
    let body = &table[2..];
    let rows = basis_rows();
    assert_eq!(body.len(), rows.len());
    for (cells, r) in body.iter().zip(&rows) {
        let want = [
            r.index.to_string(),
            r.l.to_string(),
            r.m.to_string().replace('-', "−"),
            r.polynomial.clone(),
            r.norm_expr.clone(),
        ];
        assert_eq!(cells.as_slice(), want.as_slice(), "README row {}", r.index);
    }
    let basis = Basis::new(4);
    let mut max_err = 0.0_f64;
    for d in directions() {
        let y = basis.eval_vec(d);
        for r in &rows {
            let err = (eval_formula(&r.polynomial, d) - y[r.index]).abs();
            max_err = max_err.max(err);
            assert!(
                err < 1e-5,
                "README row {} ({}) at {d:?}: {err}",
                r.index,
                r.polynomial
            );
        }
    }
    eprintln!("README basis table: max |rounded polynomial − library| = {max_err:.3e}");
}

// ---------------------------------------------------------------------------------------------
// JSON schemas: a validator for exactly the keywords the three schemas use (unknown keywords
// panic, so no constraint is silently skipped).

fn schema(name: &str) -> Value {
    read_json(&format!("schema/{name}"))
}

fn validate(schema: &Value, v: &Value, at: &str, errors: &mut Vec<String>) {
    let obj = schema.as_object().expect("schema object");
    for (key, s) in obj {
        match key.as_str() {
            "$schema" | "$id" | "title" | "description" => {}
            "$ref" => {
                let target = self::schema(s.as_str().expect("$ref string"));
                validate(&target, v, at, errors);
            }
            "type" => {
                let ok = match s.as_str().expect("type string") {
                    "object" => v.is_object(),
                    "array" => v.is_array(),
                    "string" => v.is_string(),
                    "number" => v.is_number(),
                    "integer" => v.as_i64().is_some() || v.as_u64().is_some(),
                    t => panic!("unsupported type {t}"),
                };
                if !ok {
                    errors.push(format!("{at}: not of type {s}"));
                }
            }
            "const" => {
                if v != s {
                    errors.push(format!("{at}: {v} ≠ const {s}"));
                }
            }
            "anyOf" => {
                let any = s.as_array().expect("anyOf").iter().any(|alt| {
                    let mut e = Vec::new();
                    validate(alt, v, at, &mut e);
                    e.is_empty()
                });
                if !any {
                    errors.push(format!("{at}: {v} matches no anyOf alternative"));
                }
            }
            "properties" => {
                if let Some(o) = v.as_object() {
                    for (name, ps) in s.as_object().expect("properties") {
                        if let Some(pv) = o.get(name) {
                            validate(ps, pv, &format!("{at}/{name}"), errors);
                        }
                    }
                }
            }
            "required" => {
                if let Some(o) = v.as_object() {
                    for r in s.as_array().expect("required") {
                        let r = r.as_str().expect("required name");
                        if !o.contains_key(r) {
                            errors.push(format!("{at}: missing required {r}"));
                        }
                    }
                }
            }
            "additionalProperties" => {
                assert_eq!(
                    s,
                    &Value::Bool(false),
                    "only additionalProperties: false is used"
                );
                let props = obj["properties"].as_object().expect("properties");
                if let Some(o) = v.as_object() {
                    for k in o.keys().filter(|k| !props.contains_key(*k)) {
                        errors.push(format!("{at}: unknown property {k}"));
                    }
                }
            }
            "items" => {
                if let Some(a) = v.as_array() {
                    for (i, item) in a.iter().enumerate() {
                        validate(s, item, &format!("{at}/{i}"), errors);
                    }
                }
            }
            "minItems" | "maxItems" => {
                if let Some(a) = v.as_array() {
                    let n = s.as_u64().expect("count") as usize;
                    if (key == "minItems" && a.len() < n) || (key == "maxItems" && a.len() > n) {
                        errors.push(format!("{at}: {} items violates {key} {n}", a.len()));
                    }
                }
            }
            "uniqueItems" => {
                if let Some(a) = v.as_array() {
                    let set: BTreeSet<String> = a.iter().map(Value::to_string).collect();
                    if set.len() != a.len() {
                        errors.push(format!("{at}: items not unique"));
                    }
                }
            }
            "minimum" => {
                if let Some(x) = v.as_f64() {
                    if x < f(s) {
                        errors.push(format!("{at}: {x} < minimum {s}"));
                    }
                }
            }
            k => panic!("schema keyword {k} not supported by the test validator"),
        }
    }
}

fn errors_of(schema_name: &str, v: &Value) -> Vec<String> {
    let mut e = Vec::new();
    validate(&schema(schema_name), v, "", &mut e);
    e
}

const ROOT_SCHEMA: &str = "glTF.EXT_sh_radiance_transfer.schema.json";
const ENV_SCHEMA: &str = "environment.schema.json";
const PRIM_SCHEMA: &str = "mesh.primitive.EXT_sh_radiance_transfer.schema.json";

fn sample_environment() -> Environment {
    Environment {
        name: "default".into(),
        source: "default".into(),
        basis: extension::BASIS.into(),
        bands: 2,
        coefficients: vec![
            [1.0, 0.9, 0.8],
            [0.1, 0.2, 0.3],
            [0.5, 0.4, 0.3],
            [-0.1, 0.0, 0.1],
        ],
        rotation: [0.0, 0.0, 0.0, 1.0],
        window: None,
        lights: Vec::new(),
    }
}

fn sample_primitive() -> Primitive {
    Primitive {
        transfer: TransferKind::Shadowed,
        bands: 2,
        packing: Packing::Custom,
        attributes: vec!["_SH_TRANSFER_0".into()],
        environment: 0,
        samples: 64,
        channels: None,
        bounces: None,
        quantization: None,
        sampler: None,
        importance: None,
        seed: Some(9),
        lights: Vec::new(),
    }
}

/// The `const` values of a schema property's `anyOf`, in order (an open enum's `{"type":
/// "string"}` entry, which admits later values, has none).
fn schema_names(schema_name: &str, path: &[&str]) -> Vec<String> {
    let mut s = schema(schema_name);
    for key in path {
        s = s["properties"][key].clone();
    }
    s["anyOf"]
        .as_array()
        .unwrap_or_else(|| panic!("{schema_name} {path:?} has anyOf"))
        .iter()
        .filter_map(|c| c["const"].as_str().map(str::to_string))
        .collect()
}

fn names<T: Named>() -> Vec<String> {
    T::ALL.iter().map(|v| v.name().to_string()).collect()
}

/// Every enum the extension stores by name has exactly the schema's values, in its order.
#[test]
fn extension_enums_are_the_schema_values() {
    assert_eq!(
        names::<TransferKind>(),
        schema_names(PRIM_SCHEMA, &["transfer"])
    );
    assert_eq!(names::<Packing>(), schema_names(PRIM_SCHEMA, &["packing"]));
    assert_eq!(names::<PointSet>(), schema_names(PRIM_SCHEMA, &["sampler"]));
    assert_eq!(
        names::<Importance>(),
        schema_names(PRIM_SCHEMA, &["importance"])
    );
    assert_eq!(
        names::<WindowKind>(),
        schema_names(ENV_SCHEMA, &["window", "kind"])
    );
    // A value outside the schema is refused with the list of valid ones.
    let mut bad = serde_json::to_value(sample_primitive()).expect("serialise");
    bad["packing"] = json!("vertex");
    let err = serde_json::from_value::<Primitive>(bad).expect_err("unknown packing");
    assert!(err.to_string().contains("\"texcoord\""), "{err}");
}

/// The schemas list exactly the fields serde writes (camelCase), all required, nothing else.
#[test]
fn schemas_mirror_the_extension_types() {
    let root = serde_json::to_value(Root {
        environments: vec![sample_environment()],
    })
    .expect("serialise");
    let cases = [
        (ROOT_SCHEMA, root.clone()),
        (
            ENV_SCHEMA,
            serde_json::to_value(sample_environment()).expect("serialise"),
        ),
        (
            ENV_SCHEMA,
            serde_json::to_value(Environment {
                window: Some(extension::Window {
                    kind: WindowKind::Sloan,
                    parameter: 0.07,
                }),
                ..sample_environment()
            })
            .expect("serialise"),
        ),
        (
            PRIM_SCHEMA,
            serde_json::to_value(sample_primitive()).expect("serialise"),
        ),
        (
            PRIM_SCHEMA,
            serde_json::to_value(Primitive {
                transfer: TransferKind::Interreflected,
                channels: Some(3),
                bounces: Some(2),
                sampler: Some(PointSet::Sobol),
                importance: Some(Importance::Cosine),
                ..sample_primitive()
            })
            .expect("serialise"),
        ),
        (
            PRIM_SCHEMA,
            serde_json::to_value(Primitive {
                quantization: Some(extension::Quantization {
                    component_type: 5123,
                    offset: vec![-0.5, 0.0, 0.25, 1.0],
                    scale: vec![1.0, 0.0, 0.5, 2.0],
                }),
                ..sample_primitive()
            })
            .expect("serialise"),
        ),
    ];
    // Optional fields (serde `default` + `skip_serializing_if`) are in the schema's properties
    // but not in `required`.
    let optional: BTreeSet<&str> = [
        "channels",
        "bounces",
        "window",
        "quantization",
        "sampler",
        "importance",
        "seed",
    ]
    .into();
    for (name, value) in &cases {
        let s = schema(name);
        assert_eq!(
            s["$schema"], "https://json-schema.org/draft/2020-12/schema",
            "{name}"
        );
        assert_eq!(s["type"], "object", "{name}");
        assert_eq!(
            s["additionalProperties"], false,
            "{name}: serde denies unknown fields"
        );
        let fields: BTreeSet<&str> = value
            .as_object()
            .expect("object")
            .keys()
            .map(String::as_str)
            .collect();
        let props: BTreeSet<&str> = s["properties"]
            .as_object()
            .expect("properties")
            .keys()
            .map(String::as_str)
            .collect();
        let required: BTreeSet<&str> = s["required"]
            .as_array()
            .expect("required")
            .iter()
            .filter_map(Value::as_str)
            .collect();
        let all: BTreeSet<&str> = match *name {
            PRIM_SCHEMA => fields
                .union(
                    &[
                        "channels",
                        "bounces",
                        "quantization",
                        "sampler",
                        "importance",
                        "seed",
                        "lights",
                    ]
                    .into(),
                )
                .copied()
                .collect(),
            ENV_SCHEMA => fields
                .union(&["window", "lights"].into())
                .copied()
                .collect(),
            _ => fields.clone(),
        };
        assert_eq!(props, all, "{name}: properties vs extension.rs fields");
        let non_optional: BTreeSet<&str> = fields.difference(&optional).copied().collect();
        assert_eq!(
            required, non_optional,
            "{name}: every non-optional field of extension.rs is required"
        );
        assert_eq!(
            errors_of(name, value),
            Vec::<String>::new(),
            "{name}: serialised sample must validate"
        );
    }
    assert_eq!(
        schema(ENV_SCHEMA)["properties"]["basis"]["const"],
        extension::BASIS
    );
    // The packing names of the schema are those of `shbake::pack::Packing`.
    let prim_schema = schema(PRIM_SCHEMA);
    let packings: BTreeSet<&str> = prim_schema["properties"]["packing"]["anyOf"]
        .as_array()
        .expect("anyOf")
        .iter()
        .filter_map(|a| a["const"].as_str())
        .collect();
    let want: BTreeSet<&str> = [
        shbake::pack::Packing::Texcoord,
        shbake::pack::Packing::Custom,
    ]
    .iter()
    .map(|p| p.name())
    .collect();
    assert_eq!(packings, want);
    let kinds: BTreeSet<&str> = prim_schema["properties"]["transfer"]["anyOf"]
        .as_array()
        .expect("anyOf")
        .iter()
        .filter_map(|a| a["const"].as_str())
        .collect();
    let want: BTreeSet<&str> = [
        shbake::transfer::TransferKind::Unshadowed,
        shbake::transfer::TransferKind::Shadowed,
        shbake::transfer::TransferKind::Interreflected,
    ]
    .iter()
    .map(|k| k.name())
    .collect();
    assert_eq!(kinds, want);
}

/// The validator and the schemas reject what extension.rs rejects (and a bit more).
#[test]
fn schemas_reject_malformed_objects() {
    let good = serde_json::to_value(sample_primitive()).expect("serialise");
    let mut missing = good.clone();
    missing.as_object_mut().expect("object").remove("samples");
    let mut extra = good.clone();
    extra["shadowRays"] = json!(3);
    let mut wrong_type = good.clone();
    wrong_type["bands"] = json!("3");
    for bad in [&missing, &extra, &wrong_type] {
        assert!(
            !errors_of(PRIM_SCHEMA, bad).is_empty(),
            "schema accepts {bad}"
        );
        assert!(
            serde_json::from_value::<Primitive>(bad.clone()).is_err(),
            "serde accepts {bad}"
        );
    }
    let mut packing = good.clone();
    packing["packing"] = json!("interleaved");
    assert!(!errors_of(PRIM_SCHEMA, &packing).is_empty());
    let mut env = serde_json::to_value(sample_environment()).expect("serialise");
    env["basis"] = json!("real-y-up");
    assert!(!errors_of(ENV_SCHEMA, &env).is_empty());
    env["basis"] = json!(extension::BASIS);
    env["rotation"] = json!([0.0, 0.0, 1.0]);
    assert!(!errors_of(ENV_SCHEMA, &env).is_empty());
    assert!(serde_json::from_value::<Environment>(env).is_err());
    let root = json!({"environments": [{"name": "x"}]});
    assert!(
        !errors_of(ROOT_SCHEMA, &root).is_empty(),
        "$ref into environment.schema.json"
    );
}

/// The README's JSON example deserialises into the extension types, validates against the
/// schemas and is internally consistent (counts, attribute names, accessor references).
#[test]
fn readme_json_example_conforms() {
    let readme = read("README.md");
    let blocks: Vec<Value> = readme
        .split("```json\n")
        .skip(1)
        .map(|b| {
            let body = b.split("```").next().expect("closed block");
            serde_json::from_str(body).unwrap_or_else(|e| panic!("README json block: {e}\n{body}"))
        })
        .collect();
    let doc = blocks
        .iter()
        .find(|b| b.get("extensionsUsed").is_some())
        .expect("README has a glTF JSON example");
    assert!(doc["extensionsUsed"]
        .as_array()
        .expect("array")
        .contains(&json!(extension::NAME)));
    assert!(
        doc.get("extensionsRequired").is_none(),
        "the extension is never required"
    );

    let root_v = &doc["extensions"][extension::NAME];
    assert_eq!(errors_of(ROOT_SCHEMA, root_v), Vec::<String>::new());
    let root: Root =
        serde_json::from_value(root_v.clone()).expect("example root parses as extension::Root");
    for e in &root.environments {
        assert_eq!(e.coefficients.len(), e.bands * e.bands);
        assert_eq!(e.basis, extension::BASIS);
    }
    let mut found = 0;
    for mesh in doc["meshes"].as_array().expect("meshes") {
        for prim in mesh["primitives"].as_array().expect("primitives") {
            let Some(ext) = prim["extensions"].get(extension::NAME) else {
                continue;
            };
            found += 1;
            assert_eq!(errors_of(PRIM_SCHEMA, ext), Vec::<String>::new());
            let p: Primitive =
                serde_json::from_value(ext.clone()).expect("example primitive parses");
            let c = p.packing.components();
            assert_eq!(p.attributes.len(), (p.bands * p.bands).div_ceil(c));
            assert!(p.environment < root.environments.len());
            assert!(p.bands <= root.environments[p.environment].bands);
            for a in &p.attributes {
                assert!(
                    prim["attributes"].get(a).is_some(),
                    "attribute {a} exists on the primitive"
                );
                let prefix = if c == 2 { "TEXCOORD_" } else { "_SH_TRANSFER_" };
                assert!(
                    a.starts_with(prefix),
                    "{a} fits packing {}",
                    p.packing.name()
                );
            }
        }
    }
    assert_eq!(found, 1);
}

// ---------------------------------------------------------------------------------------------
// Test vectors.

const TOL: f64 = 1e-6;

#[test]
fn test_vectors_match_the_library() {
    let tv = read_json("test-vectors.json");
    let keys: BTreeSet<&str> = tv
        .as_object()
        .expect("object")
        .keys()
        .map(String::as_str)
        .collect();
    assert_eq!(
        keys,
        BTreeSet::from(["asset", "bands", "environment", "vertices"])
    );
    let bands = tv["bands"].as_u64().expect("bands") as usize;
    assert_eq!(bands, 3);
    let n = bands * bands;
    let env: Vec<DVec3> = tv["environment"]
        .as_array()
        .expect("environment")
        .iter()
        .map(vec3)
        .collect();
    assert_eq!(env.len(), n);
    let basis = Basis::new(bands);
    let mut g = vec![0.0; n];
    let verts = tv["vertices"].as_array().expect("vertices");
    assert!(verts.len() >= 4);
    let (mut max_g, mut max_r) = (0.0_f64, 0.0_f64);
    for (k, v) in verts.iter().enumerate() {
        let normal = vec3(&v["normal"]);
        assert!(
            (normal.length() - 1.0).abs() < TOL,
            "vertex {k}: normal is unit"
        );
        unshadowed_transfer(&basis, normal.normalize(), &mut g);
        let file_g: Vec<f64> = v["transfer"]
            .as_array()
            .expect("transfer")
            .iter()
            .map(f)
            .collect();
        assert_eq!(file_g.len(), n);
        for i in 0..n {
            let err = (file_g[i] - g[i]).abs();
            max_g = max_g.max(err);
            assert!(
                err < TOL,
                "vertex {k} g_{i}: file {} vs library {}",
                file_g[i],
                g[i]
            );
        }
        let want: DVec3 = env.iter().zip(&g).map(|(l, gi)| *l * *gi).sum();
        let from_file: DVec3 = env.iter().zip(&file_g).map(|(l, gi)| *l * *gi).sum();
        let r = vec3(&v["radiance"]);
        max_r = max_r.max((r - want).abs().max_element());
        assert!(
            (r - want).abs().max_element() < TOL,
            "vertex {k}: radiance {r} vs {want}"
        );
        assert!(
            (r - from_file).abs().max_element() < TOL,
            "vertex {k}: radiance vs its own transfer"
        );
    }
    // Independent of the library's recurrence: eq. (6) from the hand-derived polynomial table and
    // Â_l/π = 1, 2/3, 1/4 (eq. 7).
    let rows = basis_rows();
    let a_over_pi = [1.0, 2.0 / 3.0, 0.25];
    for (k, v) in verts.iter().enumerate() {
        let d = vec3(&v["normal"]).normalize();
        for r in rows.iter().take(n) {
            let y: f64 = r
                .terms
                .iter()
                .map(|t| {
                    t[0] as f64
                        * d.x.powi(t[1] as i32)
                        * d.y.powi(t[2] as i32)
                        * d.z.powi(t[3] as i32)
                })
                .sum::<f64>()
                * r.norm;
            let file = f(&v["transfer"][r.index]);
            assert!(
                (a_over_pi[r.l] * y - file).abs() < 1e-12,
                "vertex {k} g_{}: table gives {}, file {file}",
                r.index,
                a_over_pi[r.l] * y
            );
        }
    }
    // The environment is deliberately asymmetric: no zero and no repeated coefficient.
    let flat: Vec<f64> = env.iter().flat_map(|c| c.to_array()).collect();
    assert!(flat.iter().all(|x| *x != 0.0));
    let distinct: BTreeSet<u64> = flat.iter().map(|x| x.to_bits()).collect();
    assert_eq!(distinct.len(), flat.len());
    eprintln!("test vectors: max |Δg| = {max_g:.3e}, max |Δradiance| = {max_r:.3e}");
}

fn accessor_f32(gltf: &Value, buffer: &[u8], index: usize) -> Vec<[f32; 3]> {
    let acc = &gltf["accessors"][index];
    assert_eq!(acc["componentType"], 5126);
    assert_eq!(acc["type"], "VEC3");
    let view = &gltf["bufferViews"][acc["bufferView"].as_u64().expect("view") as usize];
    let start = view["byteOffset"].as_u64().unwrap_or(0) as usize
        + acc["byteOffset"].as_u64().unwrap_or(0) as usize;
    let count = acc["count"].as_u64().expect("count") as usize;
    assert!(start + 12 * count <= buffer.len());
    (0..count)
        .map(|v| {
            let c = |k: usize| {
                let o = start + 12 * v + 4 * k;
                f32::from_le_bytes([buffer[o], buffer[o + 1], buffer[o + 2], buffer[o + 3]])
            };
            [c(0), c(1), c(2)]
        })
        .collect()
}

/// The asset named by the vectors holds exactly their positions and normals, and is a sane glTF
/// (outward counter-clockwise triangles, POSITION min/max, no extension yet).
#[test]
fn test_vector_asset_matches_the_vectors() {
    let tv = read_json("test-vectors.json");
    let rel = tv["asset"].as_str().expect("asset path");
    let gltf = read_json(rel);
    assert_eq!(gltf["asset"]["version"], "2.0");
    assert!(
        gltf.get("extensionsUsed").is_none(),
        "the vectors' asset is bake input"
    );
    let uri = gltf["buffers"][0]["uri"].as_str().expect("uri");
    let b64 = uri
        .strip_prefix("data:application/octet-stream;base64,")
        .expect("data URI");
    let buffer = base64::engine::general_purpose::STANDARD
        .decode(b64)
        .expect("base64");
    assert_eq!(
        buffer.len() as u64,
        gltf["buffers"][0]["byteLength"].as_u64().expect("len")
    );

    let prim = &gltf["meshes"][0]["primitives"][0];
    let pos = accessor_f32(
        &gltf,
        &buffer,
        prim["attributes"]["POSITION"].as_u64().expect("pos") as usize,
    );
    let nrm = accessor_f32(
        &gltf,
        &buffer,
        prim["attributes"]["NORMAL"].as_u64().expect("nrm") as usize,
    );
    let verts = tv["vertices"].as_array().expect("vertices");
    assert_eq!(pos.len(), verts.len());
    for (k, v) in verts.iter().enumerate() {
        let p = vec3(&v["position"]);
        let n = vec3(&v["normal"]);
        for c in 0..3 {
            assert_eq!(
                p[c],
                f64::from(pos[k][c]),
                "vertex {k} position[{c}] exactly as stored"
            );
            assert_eq!(
                n[c],
                f64::from(nrm[k][c]),
                "vertex {k} normal[{c}] exactly as stored"
            );
        }
    }
    let acc = &gltf["accessors"][prim["attributes"]["POSITION"].as_u64().expect("pos") as usize];
    for c in 0..3 {
        let lo = pos.iter().map(|p| p[c]).fold(f32::INFINITY, f32::min);
        let hi = pos.iter().map(|p| p[c]).fold(f32::NEG_INFINITY, f32::max);
        assert_eq!(f(&acc["min"][c]), f64::from(lo));
        assert_eq!(f(&acc["max"][c]), f64::from(hi));
    }

    // Indices: u16, in range, triangles wound counter-clockwise seen from outside.
    let ia = &gltf["accessors"][prim["indices"].as_u64().expect("indices") as usize];
    assert_eq!(ia["componentType"], 5123);
    let view = &gltf["bufferViews"][ia["bufferView"].as_u64().expect("view") as usize];
    let start = view["byteOffset"].as_u64().unwrap_or(0) as usize;
    let count = ia["count"].as_u64().expect("count") as usize;
    assert_eq!(count % 3, 0);
    let idx: Vec<usize> = (0..count)
        .map(|i| u16::from_le_bytes([buffer[start + 2 * i], buffer[start + 2 * i + 1]]) as usize)
        .collect();
    assert!(idx.iter().all(|&i| i < pos.len()));
    let p: Vec<DVec3> = pos
        .iter()
        .map(|q| DVec3::new(q[0].into(), q[1].into(), q[2].into()))
        .collect();
    let centroid = p.iter().copied().sum::<DVec3>() / p.len() as f64;
    for t in idx.chunks(3) {
        let (a, b, c) = (p[t[0]], p[t[1]], p[t[2]]);
        let face_n = (b - a).cross(c - a);
        assert!(
            face_n.dot((a + b + c) / 3.0 - centroid) > 0.0,
            "triangle {t:?} faces outward"
        );
    }
    // Smooth normals point away from the centroid.
    for (k, q) in p.iter().enumerate() {
        let n = DVec3::new(nrm[k][0].into(), nrm[k][1].into(), nrm[k][2].into());
        assert!(n.dot(*q - centroid) > 0.0);
    }
}

/// The vectors do exercise every basis function: no transfer coefficient vanishes at every vertex.
#[test]
fn test_vectors_exercise_every_coefficient() {
    let tv = read_json("test-vectors.json");
    let verts = tv["vertices"].as_array().expect("vertices");
    for i in 0..9 {
        let max = verts
            .iter()
            .map(|v| f(&v["transfer"][i]).abs())
            .fold(0.0, f64::max);
        assert!(
            max > 1e-3,
            "coefficient {i} is (nearly) zero at every vertex"
        );
    }
}

/// Every relative link of the README into the extension folder resolves (links to ../ are the
/// shared convention documents, written separately).
#[test]
fn readme_links_resolve() {
    let readme = read("README.md");
    let mut checked = 0;
    for part in readme.split("](").skip(1) {
        let target = part.split(')').next().unwrap_or_default();
        if target.starts_with("http") || target.starts_with('#') || target.starts_with("../") {
            continue;
        }
        assert!(
            spec_dir().join(target).is_file(),
            "README links to missing {target}"
        );
        checked += 1;
    }
    assert!(
        checked >= 8,
        "expected links to schemas, shaders, table and vectors"
    );
}
