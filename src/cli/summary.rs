//! The text printed after a bake: what was baked, in what time and memory, what was passed
//! through or shared, and the automatic choices.

use super::proc_kib;
use std::path::Path;

/// The automatic choices: each band candidate's error and the choice, the sample histogram
/// and the clear-vertex count.
pub(super) fn choices_summary(c: &shbake::bake::Choices) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    if c.bands.auto {
        let errs: Vec<String> = c
            .bands
            .candidates
            .iter()
            .map(|(n, e)| format!("{n}: {:.3}%", 100.0 * e))
            .collect();
        let _ = writeln!(
            s,
            "bands auto: truncation error of the shaded result per band count {}; held to {:.3}%, chose {} bands.",
            errs.join(", "),
            100.0 * c.bands.tolerance,
            c.bands.bands
        );
        if !c.bands.converged() {
            let _ = writeln!(
                s,
                "warning: bands auto did not converge: no count at least two below --max-bands {} is within {:.3}% of it, so the shaded result may have detail past {} bands and the {} stored are not shown to meet --tolerance; raise --max-bands or --tolerance.",
                c.bands.max_bands,
                100.0 * c.bands.tolerance,
                c.bands.max_bands,
                c.bands.bands,
            );
        }
    }
    if let Some(truth) = &c.bands.truth {
        let errs: Vec<String> = truth
            .iter()
            .map(|(n, e)| format!("{n}: {:.2}%", 100.0 * e.corrected()))
            .collect();
        let noise = truth.first().map_or(0.0, |(_, e)| e.noise);
        let _ = writeln!(
            s,
            "against the lighting itself (ground truth of the first environment's whole map on {} vertices, its noise {:.2}% taken out): {}.",
            truth.first().map_or(0, |(_, e)| e.vertices),
            100.0 * noise,
            errs.join(", ")
        );
    }
    let st = &c.samples;
    if c.samples_auto || c.clear_vertices > 0 {
        let hist: Vec<String> = st
            .histogram
            .iter()
            .map(|(b, k)| format!("≤{b}: {k}"))
            .collect();
        let _ = writeln!(
            s,
            "samples{}: {} vertices clear (exact unshadowed, no rays){}; rays per vertex min {} median {} mean {:.1} max {}; histogram {}.",
            if c.samples_auto { " auto" } else { "" },
            c.clear_vertices,
            if c.samples_auto { format!(", {} stopped at --max-samples", c.unconverged_vertices) } else { String::new() },
            st.min, st.median, st.mean, st.max,
            hist.join(", ")
        );
    }
    s
}

/// The one-paragraph summary printed after a bake.
pub(super) fn summary(
    input: &Path,
    output: &Path,
    opts: &shbake::bake::BakeOptions,
    r: &shbake::bake::BakeReport,
    elapsed: std::time::Duration,
) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let secs = r.transfer_time.as_secs_f64();
    let mrays = if secs > 0.0 {
        r.rays as f64 / secs / 1e6
    } else {
        0.0
    };
    let _ = writeln!(
        s,
        "baked {} → {} (engine {}, {} packing): {} primitive placements, {} vertices, {} triangles; {} rays in {:.2} s ({:.1} Mrays/s); total {:.2} s (import {:.2}, transfer {:.2}, project {:.2}, write {:.2}).",
        input.display(), output.display(), opts.engine.name(), opts.packing.name(), r.placements, r.vertices, r.triangles, r.rays, secs, mrays,
        elapsed.as_secs_f64(), r.import_time.as_secs_f64(), secs, r.project_time.as_secs_f64(), r.write_time.as_secs_f64()
    );
    if let Some(ir) = &r.interreflection {
        let added: Vec<String> = ir
            .bounces
            .iter()
            .map(|b| format!("{:.2e} ({:.2} s)", b.mean_added, b.time.as_secs_f64()))
            .collect();
        let _ = writeln!(
            s,
            "interreflection: {} bounces, stopped by {:?}; mean light added per bounce {}; {} hits kept ({:.1} MB){}.",
            ir.bounces.len().saturating_sub(1),
            ir.stop,
            added.join(", "),
            ir.stored_hits,
            ir.hit_bytes as f64 / 1e6,
            if r.channels == 3 { "; RGB transfer (coloured albedo)" } else { "" },
        );
    }
    let peak = proc_kib("/proc/self/status", "VmHWM:")
        .map(|kib| format!("peak {}, ", shbake::memory::format_size(kib * 1024)))
        .unwrap_or_default();
    let _ = writeln!(s, "memory: {peak}estimated {}.", r.memory.describe());
    for (e, lights) in r.lights.iter().enumerate() {
        for (j, l) in lights.iter().enumerate() {
            let d = glam::DVec3::from_array(l.direction);
            let _ = writeln!(
                s,
                "light {j} of environment {e}: elevation {:.2}°, azimuth {:.2}°, radius {:.2}°, irradiance [{:.4}, {:.4}, {:.4}], {}.",
                d.y.clamp(-1.0, 1.0).asin().to_degrees(),
                d.z.atan2(d.x).to_degrees(),
                l.angular_radius.to_degrees(),
                l.irradiance[0], l.irradiance[1], l.irradiance[2],
                match shbake::extension::Named::name(l.mode) {
                    "light" => "a KHR_lights_punctual light".to_string(),
                    _ => format!("baked ({} rays per vertex, {:.2} s)", opts.lights.samples, r.lights_time.as_secs_f64()),
                }
            );
        }
    }
    if r.write.lights_removed > 0 {
        let _ = writeln!(
            s,
            "re-bake: removed {} KHR_lights_punctual light(s) of the earlier bake.",
            r.write.lights_removed
        );
    }
    if r.write.duplicated_meshes > 0 {
        let _ = writeln!(s, "{} meshes placed by several nodes were duplicated, one per placement (world-space transfer differs).", r.write.duplicated_meshes);
    }
    if r.write.ibl_removed.0 > 0 {
        let (l, i, v) = r.write.ibl_removed;
        let _ = writeln!(s, "re-bake: removed the EXT_lights_image_based output of the earlier bake ({l} light, {i} images, {v} bufferViews).");
    }
    if r.write.shared_meshes > 0 {
        let worst = r.write.shared.iter().map(|m| m.error).fold(0.0, f64::max);
        let _ = writeln!(s, "{} nodes or instances share another's baked mesh (same transfer; largest shaded-radiance difference {:.3}%), saving {} bytes.", r.write.shared_meshes, worst * 100.0, r.write.bytes_saved);
    }
    for g in &r.write.instance_groups {
        let _ = writeln!(
            s,
            "EXT_mesh_gpu_instancing node {}: {} instances in {} group{} sharing one baked mesh each{}.",
            g.node,
            g.instances,
            g.groups,
            if g.groups == 1 { "" } else { "s" },
            match g.nodes_added.as_slice() {
                [] => String::new(),
                [one] => format!(" (the second group is the new child node {one})"),
                [first, .., last] => format!(
                    " (groups after the first are the new child nodes {first}..{last})"
                ),
            }
        );
    }
    if r.write.deindexed_primitives > 0 {
        let _ = writeln!(
            s,
            "{} primitives without NORMAL were unwelded (flat normals, as the glTF spec requires).",
            r.write.deindexed_primitives
        );
    }
    for k in &r.skipped {
        let _ = writeln!(
            s,
            "passed through untouched: mesh {} primitive {} ({})",
            k.mesh, k.primitive, k.mode
        );
    }
    let q = &r.quantization;
    if q.candidates
        .iter()
        .any(|c| c.storage != shbake::pack::Storage::F32)
    {
        let measured: Vec<String> = q
            .candidates
            .iter()
            .map(|c| {
                format!(
                    "{} {} B/vertex {:.3e}",
                    c.storage.name(),
                    c.bytes_per_vertex,
                    c.error
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "quantize: stored {} (relative RMS error of the shaded result, worst environment: {}; tolerance {}).",
            q.chosen.name(),
            measured.join(", "),
            q.tolerance
        );
    }
    for w in &r.write.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    s
}
