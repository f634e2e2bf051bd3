// Colours a 2-D field into an rgba8 texture, off-screen. Prepended with common.wgsl. Twin of
// colormap::colorize in src/colormap.rs: the same palette (uploaded from the host), the same
// quantisation of 1/κ, the same row order (+y up: field row j goes to image row ny - 1 - j), the
// same hatch below the 1/κ floor and the same contour at it.

// Mirrors GpuColorizeParams.
struct ColorizeParams {
    // x, y: field size; z: 1 to colour unreachable points by reason, 0 for one neutral colour.
    dims: vec4<u32>,
    // x: the 1/κ of the first palette entry (ColorRange::lo); y: 255 / (hi − lo); z: the floor
    // (ColorRange::floor, 0 for none); w: padding.
    range: vec4<f32>,
}

@group(0) @binding(0) var<storage, read> samples: array<Sample>;
// 256 viridis entries, then the neutral colour, then one colour per fail code 1..=5, then the
// floor's stripe, ground and contour colours; each packed as r | g << 8 | b << 16 | a << 24.
@group(0) @binding(1) var<storage, read> palette: array<u32>;
@group(0) @binding(2) var<uniform> params: ColorizeParams;
@group(0) @binding(3) var image: texture_storage_2d<rgba8unorm, write>;

const NEUTRAL: u32 = 256u;
// colormap::FLOOR_ENTRIES: stripe, ground, contour.
const FLOOR_ENTRIES: u32 = NEUTRAL + FAIL_SLOTS + 1u;
// colormap::HATCH_PERIOD.
const HATCH_PERIOD: u32 = 8u;

// -1 unreachable, 0 feasible at or above the floor, 1 below it (colormap::colorize's `side`).
fn side(x: u32, y: u32) -> i32 {
    let s = samples[y * params.dims.x + x];
    if (s.reason != FEASIBLE) {
        return -1;
    }
    return select(0, 1, s.inv_cond < params.range.z);
}

@compute @workgroup_size(16, 16)
fn colorize(@builtin(global_invocation_id) id: vec3<u32>) {
    let nx = params.dims.x;
    let ny = params.dims.y;
    if (id.x >= nx || id.y >= ny) {
        return;
    }
    let s = samples[id.y * nx + id.x];
    let row = ny - 1u - id.y;
    let here = side(id.x, id.y);
    var contour = false;
    if (here >= 0 && params.range.z > 0.0) {
        let other = 1 - here;
        contour = (id.x > 0u && side(id.x - 1u, id.y) == other)
            || (id.x + 1u < nx && side(id.x + 1u, id.y) == other)
            || (id.y > 0u && side(id.x, id.y - 1u) == other)
            || (id.y + 1u < ny && side(id.x, id.y + 1u) == other);
    }
    var entry = NEUTRAL;
    if (here < 0) {
        if (params.dims.z == 1u) {
            entry = NEUTRAL + s.reason;
        }
    } else if (contour) {
        entry = FLOOR_ENTRIES + 2u;
    } else if (here == 1) {
        // colormap::hatch: the stripe where ⌊(x + y) / (period / 2)⌋ is even, y from the top.
        entry = FLOOR_ENTRIES + ((id.x + row) / (HATCH_PERIOD / 2u)) % 2u;
    } else {
        entry = u32(clamp((s.inv_cond - params.range.x) * params.range.y + 0.5, 0.0, 255.0));
    }
    textureStore(image, vec2<i32>(i32(id.x), i32(row)), unpack4x8unorm(palette[entry]));
}
