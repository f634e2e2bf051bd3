// Colours a 2-D field into an rgba8 texture, off-screen. Prepended with common.wgsl. Twin of
// colormap::colorize in src/colormap.rs: the same palette (uploaded from the host), the same
// quantisation of 1/κ, the same row order (+y up: field row j goes to image row ny - 1 - j).

// Mirrors GpuColorizeParams.
struct ColorizeParams {
    // x, y: field size; z: 1 to colour unreachable points by reason, 0 for one neutral colour.
    dims: vec4<u32>,
    // x: the 1/κ of the first palette entry (ColorRange::lo); y: 255 / (hi − lo); zw: padding.
    range: vec4<f32>,
}

@group(0) @binding(0) var<storage, read> samples: array<Sample>;
// 256 viridis entries, then the neutral colour, then one colour per fail code 1..=5; each packed
// as r | g << 8 | b << 16 | a << 24.
@group(0) @binding(1) var<storage, read> palette: array<u32>;
@group(0) @binding(2) var<uniform> params: ColorizeParams;
@group(0) @binding(3) var image: texture_storage_2d<rgba8unorm, write>;

const NEUTRAL: u32 = 256u;

@compute @workgroup_size(16, 16)
fn colorize(@builtin(global_invocation_id) id: vec3<u32>) {
    let nx = params.dims.x;
    let ny = params.dims.y;
    if (id.x >= nx || id.y >= ny) {
        return;
    }
    let s = samples[id.y * nx + id.x];
    var entry = NEUTRAL;
    if (s.reason == FEASIBLE) {
        entry = u32(clamp((s.inv_cond - params.range.x) * params.range.y + 0.5, 0.0, 255.0));
    } else if (params.dims.z == 1u) {
        entry = NEUTRAL + s.reason;
    }
    textureStore(image, vec2<i32>(i32(id.x), i32(ny - 1u - id.y)), unpack4x8unorm(palette[entry]));
}
