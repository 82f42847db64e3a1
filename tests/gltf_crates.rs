//! Where the `gltf` crate (and the `gltf-json` types it re-exports as `gltf::json`) does not do
//! what shbake needs, shown against the real crate next to what shbake's own code does with the
//! same input. ARCHITECTURE.md ("glTF crates") gives the decision these tests support.
//!
//! Each test asserts the crate's current behaviour. When a future version changes it, the test
//! fails: that is the moment to reconsider whether shbake's own code is still needed there.

use base64::Engine as _;
use gltf::json as gltf_json;
use shbake::scene::{accessor, asset};
use std::path::Path;

/// A `.gltf` document with one buffer holding `bin` as a base64 data URI; `body` is the rest of
/// the top-level members (without braces), written compactly.
fn doc(body: &str, bin: &[u8]) -> String {
    let b64 = base64::engine::general_purpose::STANDARD.encode(bin);
    format!(
        r#"{{"asset":{{"version":"2.0"}},{body},"buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{b64}"}}]}}"#,
        bin.len()
    )
}

/// shbake's reading of `text` as `t.gltf`.
fn shbake_parse(text: &str) -> shbake::Result<asset::SourceAsset> {
    asset::parse(Path::new("t.gltf"), text.as_bytes())
}

/// The gltf crate's typed document, written back.
fn gltf_json_roundtrip(text: &str) -> String {
    let root: gltf_json::Root = serde_json::from_str(text).unwrap();
    gltf_json::serialize::to_string(&root).unwrap()
}

/// The bytes of `buffers[0]` as the gltf crate decodes them (data URI, no import feature needed).
fn bin_of(text: &str) -> Vec<u8> {
    let v: serde_json::Value = serde_json::from_str(text).unwrap();
    let uri = v["buffers"][0]["uri"].as_str().unwrap();
    let b64 = uri.split_once(";base64,").unwrap().1;
    base64::engine::general_purpose::STANDARD
        .decode(b64)
        .unwrap()
}

fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

// ---------------------------------------------------------------------------------------------
// gltf-json's typed `Root`: deserialize → serialize is not lossless

/// `gltf::json` models the `extensions` of `asset`, of sparse accessors (and their `indices`
/// and `values`) and of animation channels, targets and samplers as empty structs, so any
/// extension there is dropped on a round trip. Justifies keeping the document as a
/// `serde_json::Value` (src/scene/asset.rs `SourceAsset::json`) and editing that Value on
/// export (src/export/) instead of writing a typed `Root`.
#[test]
fn gltf_json_drops_extensions_it_models_as_empty() {
    let bin = f32_bytes(&[0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    let body = r#""extensionsUsed":["EXT_a","EXT_s","EXT_i","EXT_v","EXT_c","EXT_t","EXT_p"],"nodes":[{"name":"n"}],"accessors":[{"componentType":5126,"count":2,"type":"SCALAR"},{"componentType":5126,"count":2,"type":"SCALAR","sparse":{"count":1,"indices":{"bufferView":0,"componentType":5125,"extensions":{"EXT_i":{"k":1}}},"values":{"bufferView":0,"byteOffset":4,"extensions":{"EXT_v":{"k":2}}},"extensions":{"EXT_s":{"k":3}}}}],"animations":[{"channels":[{"sampler":0,"target":{"node":0,"path":"translation","extensions":{"EXT_t":{"k":4}}},"extensions":{"EXT_c":{"k":5}}}],"samplers":[{"input":0,"output":1,"extensions":{"EXT_p":{"k":6}}}]}],"bufferViews":[{"buffer":0,"byteLength":24}]"#;
    let text = doc(body, &bin).replacen(
        r#""version":"2.0""#,
        r#""version":"2.0","extensions":{"EXT_a":{"k":0}}"#,
        1,
    );

    let out = gltf_json_roundtrip(&text);
    for ext in [
        "EXT_a", "EXT_s", "EXT_i", "EXT_v", "EXT_c", "EXT_t", "EXT_p",
    ] {
        let object = format!("\"{ext}\":{{");
        assert!(text.contains(&object), "{ext} is in the input");
        assert!(
            !out.contains(&object),
            "gltf-json now keeps {ext}; reconsider using its typed Root: {out}"
        );
    }

    // shbake keeps the document as read.
    let asset = shbake_parse(&text).unwrap();
    assert_eq!(serde_json::to_string(&asset.json).unwrap(), text);
}

/// `gltf::json` stores numbers in Rust types (`translation: [f32; 3]`, …), so their text is
/// rewritten: `0.123456789012` loses digits, `1` becomes `1.0`, the integer `16777217`
/// becomes `16777216.0`. Justifies the `Value` model with
/// `arbitrary_precision` (Cargo.toml, src/scene/asset.rs): untouched numbers keep their text,
/// which keeps diffs of baked files limited to what the bake changed.
#[test]
fn gltf_json_rewrites_number_text() {
    let text = doc(
        r#""nodes":[{"translation":[0.123456789012,1,16777217],"scale":[1,1,1]}]"#,
        &[0; 4],
    );
    let out = gltf_json_roundtrip(&text);
    assert!(
        out.contains(r#""translation":[0.12345679,1.0,16777216.0]"#),
        "gltf-json now keeps number text; reconsider: {out}"
    );

    let asset = shbake_parse(&text).unwrap();
    let written = serde_json::to_string(&asset.json).unwrap();
    assert!(written.contains(r#""translation":[0.123456789012,1,16777217]"#));
    assert_eq!(written, text);
}

/// `gltf::json` writes defaults the input did not have (`pbrMetallicRoughness`,
/// `emissiveFactor`, a sparse `byteOffset`) and its own member order (fields alphabetically by
/// struct, `asset` after `accessors`). Justifies `serde_json` with `preserve_order` editing the
/// input Value in place (src/export/), so a baked file differs from its input only where the
/// bake wrote.
#[test]
fn gltf_json_adds_defaults_and_reorders_members() {
    let bin = f32_bytes(&[0.0, 1.0]);
    let text = doc(
        r#""materials":[{"name":"m"}],"nodes":[{"name":"n","mesh":0}],"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"accessors":[{"type":"SCALAR","componentType":5126,"count":2,"sparse":{"count":1,"indices":{"bufferView":0,"componentType":5125},"values":{"bufferView":0}}}],"bufferViews":[{"buffer":0,"byteLength":8}]"#,
        &bin,
    );
    let out = gltf_json_roundtrip(&text);
    assert!(
        out.contains(r#""pbrMetallicRoughness":{"baseColorFactor":[1.0,1.0,1.0,1.0]"#)
            && out.contains(r#""emissiveFactor":[0.0,0.0,0.0]"#),
        "gltf-json no longer adds material defaults: {out}"
    );
    assert!(
        out.contains(r#""indices":{"bufferView":0,"byteOffset":0"#),
        "gltf-json no longer adds a sparse byteOffset: {out}"
    );
    assert!(
        out.starts_with(r#"{"accessors""#),
        "gltf-json now keeps member order: {out}"
    );
    assert!(
        out.contains(r#"{"mesh":0,"name":"n"}"#),
        "gltf-json now keeps member order: {out}"
    );

    let asset = shbake_parse(&text).unwrap();
    assert_eq!(serde_json::to_string(&asset.json).unwrap(), text);
}

// ---------------------------------------------------------------------------------------------
// gltf's validation (`Gltf::from_slice`)

/// glTF 2.0 §5.1.1 `accessor.bufferView`: "When undefined, the accessor MUST be initialized
/// with zeros". `gltf` rejects such an accessor, and reports where with its own path syntax
/// (`accessors[0].bufferView`), not a JSON pointer. Justifies shbake's own validation in
/// src/scene/accessor.rs (zeros without a view) and its JSON-pointer errors (src/scene/json.rs).
#[test]
fn gltf_rejects_accessor_without_buffer_view() {
    let text = doc(
        r#""accessors":[{"componentType":5126,"count":2,"type":"VEC3"}]"#,
        &[0; 4],
    );
    let err = gltf::Gltf::from_slice(text.as_bytes())
        .expect_err("gltf now accepts an accessor without bufferView; reconsider its validation");
    let message = err.to_string();
    assert!(message.contains("accessors[0].bufferView"), "{message}");

    let asset = shbake_parse(&text).unwrap();
    let decoded = accessor::read_f32(&asset, 0).unwrap();
    assert_eq!((decoded.count, decoded.components), (2, 3));
    assert_eq!(decoded.data, [0.0; 6]);

    // shbake's errors name the object by JSON pointer (RFC 6901).
    let bad = doc(
        r#""accessors":[{"componentType":5126,"count":2,"type":"VEC5"}]"#,
        &[0; 4],
    );
    let err = accessor::read_f32(&shbake_parse(&bad).unwrap(), 0).unwrap_err();
    assert!(err.to_string().contains("/accessors/0/type"), "{err}");
}

/// `gltf` refuses every `extensionsRequired` entry outside the few it implements, including
/// KHR_mesh_quantization (quantized positions and normals, which shbake decodes) and
/// KHR_texture_basisu (textures shbake passes through untouched). Justifies shbake's own input
/// check (src/scene/asset.rs `check_extensions`), which refuses only the compressions it cannot
/// decode.
#[test]
fn gltf_rejects_required_extensions_shbake_handles() {
    for name in ["KHR_mesh_quantization", "KHR_texture_basisu"] {
        let text = doc(
            &format!(r#""extensionsUsed":["{name}"],"extensionsRequired":["{name}"]"#),
            &[0; 4],
        );
        let err = gltf::Gltf::from_slice(text.as_bytes())
            .err()
            .unwrap_or_else(|| panic!("gltf now accepts a required {name}; reconsider"));
        assert!(err.to_string().contains("extensionsRequired[0]"), "{err}");
        shbake_parse(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

/// `gltf` does not check `asset.version`: a glTF 3.0 file passes its validation. glTF 2.0 §5.2
/// requires a loader to refuse an unknown major version. Justifies `check_version` in
/// src/scene/asset.rs.
#[test]
fn gltf_accepts_an_unknown_major_version() {
    let text = doc(r#""nodes":[{}]"#, &[0; 4]).replacen("\"2.0\"", "\"3.0\"", 1);
    assert!(
        gltf::Gltf::from_slice(text.as_bytes()).is_ok(),
        "gltf now refuses glTF 3.0; reconsider its validation"
    );
    let err = shbake_parse(&text).unwrap_err();
    assert!(err.to_string().contains("/asset/version"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// gltf's accessor reading (`gltf::mesh::Reader`, `gltf::accessor::Iter`)

/// `Reader::read_positions` always reads `[f32; 3]`, whatever the accessor's componentType:
/// KHR_mesh_quantization positions (here i16, byteStride 8) come back as `None` ("no
/// positions") when the view is tight, and the iterator panics when the view is longer (its
/// 8-byte stride is shorter than an `[f32; 3]`). Justifies shbake's
/// decoding of every component type in src/scene/accessor.rs (`read_f32`).
#[test]
fn gltf_reader_misreads_quantized_positions() {
    let mut bin = Vec::new();
    for v in [[1i16, 2, 3], [4, 5, 6], [7, 8, 9]] {
        for c in v {
            bin.extend_from_slice(&c.to_le_bytes());
        }
        bin.extend_from_slice(&[0, 0]);
    }
    bin.extend_from_slice(&[0; 8]); // the second view runs 8 bytes past the last element
    let body = r#""extensionsUsed":["KHR_mesh_quantization"],"extensionsRequired":["KHR_mesh_quantization"],"meshes":[{"primitives":[{"attributes":{"POSITION":0}},{"attributes":{"POSITION":1}}]}],"accessors":[{"bufferView":0,"componentType":5122,"count":3,"type":"VEC3"},{"bufferView":1,"componentType":5122,"count":3,"type":"VEC3"}],"bufferViews":[{"buffer":0,"byteLength":24,"byteStride":8},{"buffer":0,"byteLength":32,"byteStride":8}]"#;
    let text = doc(body, &bin);
    let gltf = gltf::Gltf::from_slice_without_validation(text.as_bytes()).unwrap();
    let data = bin_of(&text);
    let mesh = gltf.meshes().next().unwrap();
    let mut prims = mesh.primitives();
    let tight = prims.next().unwrap();
    assert!(
        tight.get(&gltf::Semantic::Positions).is_some()
            && tight.reader(|_| Some(&data)).read_positions().is_none(),
        "gltf now reads tight i16 positions; reconsider its reader"
    );
    let long = prims.next().unwrap();
    let reader = long.reader(|_| Some(&data));
    let positions = reader.read_positions().unwrap();
    let outcome = std::panic::catch_unwind(move || positions.collect::<Vec<[f32; 3]>>());
    assert!(
        outcome.is_err(),
        "gltf no longer panics on i16 positions; reconsider its reader: {outcome:?}"
    );
    let expected = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]];

    let asset = shbake_parse(&text).unwrap();
    for index in [0, 1] {
        let decoded = accessor::read_f32(&asset, index).unwrap();
        assert_eq!(decoded.data, expected.concat());
    }
}

/// glTF 2.0 §3.6.2.4: each column of a MAT2/MAT3 of 1- or 2-byte components starts on a 4-byte
/// boundary. `gltf` sizes elements without that padding (`Accessor::size` is 4 for a u8 MAT2,
/// whose elements are 8 bytes), so `Iter` reads the padding as matrix entries. Justifies the
/// column stride in src/scene/accessor.rs (`Info::element_size`, `component_offsets`).
#[test]
fn gltf_ignores_matrix_column_padding() {
    let bin = [1u8, 2, 0, 0, 3, 4, 0, 0];
    let text = doc(
        r#""accessors":[{"bufferView":0,"componentType":5121,"count":1,"type":"MAT2"}],"bufferViews":[{"buffer":0,"byteLength":8}]"#,
        &bin,
    );
    let gltf = gltf::Gltf::from_slice(text.as_bytes()).unwrap();
    let data = bin_of(&text);
    let acc = gltf.accessors().next().unwrap();
    assert_eq!(acc.size(), 4, "gltf now pads matrix columns; reconsider");
    let read: Vec<[[u8; 2]; 2]> = gltf::accessor::Iter::new(acc, |_| Some(&data[..]))
        .unwrap()
        .collect();
    assert_eq!(read, [[[1, 2], [0, 0]]]);

    let asset = shbake_parse(&text).unwrap();
    assert_eq!(
        accessor::read_f32(&asset, 0).unwrap().data,
        [1.0, 2.0, 3.0, 4.0]
    );
    assert_eq!(
        accessor::info(&asset, 0).unwrap().element_size(),
        8,
        "shbake's element size includes the padding"
    );
}

/// glTF 2.0 §3.6.2.3: sparse indices MUST strictly increase. `gltf`'s sparse iterator does not
/// check: with indices `[2, 0]` the substitution at element 0 is silently lost. shbake refuses
/// such an accessor with the JSON pointer of its `indices`. Justifies `Source::sparse` in
/// src/scene/accessor.rs.
#[test]
fn gltf_sparse_silently_drops_unordered_indices() {
    let mut bin = vec![2u8, 0, 0, 0];
    bin.extend(f32_bytes(&[5.0, 7.0]));
    let text = doc(
        r#""accessors":[{"componentType":5126,"count":3,"type":"SCALAR","sparse":{"count":2,"indices":{"bufferView":0,"componentType":5121},"values":{"bufferView":1}}}],"bufferViews":[{"buffer":0,"byteLength":2},{"buffer":0,"byteOffset":4,"byteLength":8}]"#,
        &bin,
    );
    let gltf = gltf::Gltf::from_slice(text.as_bytes()).unwrap();
    let data = bin_of(&text);
    let acc = gltf.accessors().next().unwrap();
    let read: Vec<f32> = gltf::accessor::Iter::new(acc, |_| Some(&data[..]))
        .unwrap()
        .collect();
    assert_eq!(
        read,
        [0.0, 0.0, 5.0],
        "gltf now handles unordered sparse indices"
    );

    let err = accessor::read_f32(&shbake_parse(&text).unwrap(), 0).unwrap_err();
    let message = err.to_string();
    assert!(
        message.contains("/accessors/0/sparse/indices") && message.contains("strictly increase"),
        "{message}"
    );
}

/// An accessor whose `count` does not fit in its buffer view makes `gltf::accessor::Iter::new`
/// return `None`, the same answer as for an accessor that has no data, and `read_positions`
/// then reports "no positions": neither says what is wrong or where. shbake names the accessor
/// by JSON pointer and the sizes that do not fit. Justifies `Source::dense` in
/// src/scene/accessor.rs and the `Error::Invalid` pointer (src/error.rs).
#[test]
fn gltf_out_of_range_accessor_is_none_without_reason() {
    let bin = f32_bytes(&[0.0; 3]);
    let text = doc(
        r#""meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3"}],"bufferViews":[{"buffer":0,"byteLength":12}]"#,
        &bin,
    );
    // Without validation: gltf also wants POSITION `min`/`max`, which do not matter here.
    let gltf = gltf::Gltf::from_slice_without_validation(text.as_bytes()).unwrap();
    let data = bin_of(&text);
    let acc = gltf.accessors().next().unwrap();
    assert!(gltf::accessor::Iter::<[f32; 3]>::new(acc, |_| Some(&data[..])).is_none());
    let prim = gltf.meshes().next().unwrap().primitives().next().unwrap();
    assert!(prim.reader(|_| Some(&data)).read_positions().is_none());

    let err = accessor::read_f32(&shbake_parse(&text).unwrap(), 0).unwrap_err();
    let message = err.to_string();
    assert!(
        message.contains("/accessors/0") && message.contains("exceeds buffer view length"),
        "{message}"
    );
}

// ---------------------------------------------------------------------------------------------
// gltf::import's URI handling

/// `gltf::import` resolves a relative URI with `Path::join` and reads `file:` URIs as given, so
/// `../outside.bin` and `file:///abs/path` read files outside the asset's folder, with no way
/// to confine it. shbake refuses `file:` always and `..` out of a root folder (`--root`).
/// Justifies src/scene/uri.rs (`classify`, `locate`) used by import and export alike.
#[test]
fn gltf_import_reads_outside_the_asset_folder() {
    let dir = tempfile::tempdir().unwrap();
    let outside = dir.path().join("outside.bin");
    std::fs::write(&outside, [1, 2, 3, 4]).unwrap();
    std::fs::create_dir(dir.path().join("asset")).unwrap();
    let file_uri = format!("file://{}", outside.display());
    for uri in ["../outside.bin", file_uri.as_str()] {
        let path = dir.path().join("asset/a.gltf");
        std::fs::write(
            &path,
            format!(
                r#"{{"asset":{{"version":"2.0"}},"buffers":[{{"byteLength":4,"uri":"{uri}"}}]}}"#
            ),
        )
        .unwrap();
        let (_, buffers, _) =
            gltf::import(&path).unwrap_or_else(|e| panic!("gltf now refuses {uri}: {e}"));
        assert_eq!(&buffers[0][..4], [1, 2, 3, 4], "{uri}");

        let err = asset::read_within(&path, Some(&dir.path().join("asset"))).unwrap_err();
        assert!(err.to_string().contains("/buffers/0/uri"), "{uri}: {err}");
    }
}

/// `gltf::import` panics (an `unwrap` on the percent-decoding) on a relative URI whose escapes
/// do not decode to UTF-8, such as `%FF.bin`. shbake returns an error naming the URI's JSON
/// pointer. Justifies src/scene/uri.rs (`classify`).
#[test]
fn gltf_import_panics_on_a_non_utf8_uri() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.gltf");
    std::fs::write(
        &path,
        r#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":4,"uri":"%FF.bin"}]}"#,
    )
    .unwrap();
    let p = path.clone();
    let outcome = std::panic::catch_unwind(move || gltf::import(&p).map(|_| ()));
    assert!(
        outcome.is_err(),
        "gltf::import no longer panics on %FF; reconsider: {outcome:?}"
    );

    let err = asset::read(&path).unwrap_err();
    assert!(err.to_string().contains("/buffers/0/uri"), "{err}");
}
