// The ground: a square at y = 0 under the camera with a grid, the characters' shadows (3x3 PCF
// on the shadow map, or one tap when params.y is 2) and a fade into the sky colour towards the
// horizon.

struct Globals {
    view_proj: mat4x4<f32>,
    light_view_proj: mat4x4<f32>,
    light_dir: vec4<f32>,
    eye: vec4<f32>,
    sky: vec4<f32>,
    ground: vec4<f32>,
    params: vec4<f32>,
};

@group(0) @binding(0) var<uniform> globals: Globals;
@group(0) @binding(1) var shadow_map: texture_depth_2d;
@group(0) @binding(2) var shadow_sampler: sampler_comparison;

const HALF_SIZE: f32 = 60.0;

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) index: u32) -> VertexOut {
    // Two triangles, counter-clockwise seen from above.
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(-1.0, 1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(1.0, -1.0),
    );
    let centre = floor(globals.eye.xz);
    let xz = centre + corners[index] * HALF_SIZE;
    var out: VertexOut;
    out.world = vec3<f32>(xz.x, 0.0, xz.y);
    out.clip = globals.view_proj * vec4<f32>(out.world, 1.0);
    return out;
}

fn encode_srgb(c: vec3<f32>) -> vec3<f32> {
    let lo = c * 12.92;
    let hi = 1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(hi, lo, c <= vec3<f32>(0.0031308));
}

fn lit_fraction(world: vec3<f32>) -> f32 {
    let p = globals.light_view_proj * vec4<f32>(world, 1.0);
    let ndc = p.xyz / p.w;
    let uv = vec2<f32>(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5);
    let inside = all(uv >= vec2<f32>(0.0)) && all(uv <= vec2<f32>(1.0)) && ndc.z <= 1.0;
    if !(inside && globals.params.y > 0.5) {
        return 1.0;
    }
    if globals.params.y > 1.5 {
        return textureSampleCompareLevel(shadow_map, shadow_sampler, uv, ndc.z - 0.002);
    }
    let texel = globals.params.z;
    var sum = 0.0;
    for (var dy = -1; dy <= 1; dy++) {
        for (var dx = -1; dx <= 1; dx++) {
            let offset = vec2<f32>(f32(dx), f32(dy)) * texel;
            sum += textureSampleCompareLevel(shadow_map, shadow_sampler, uv + offset, ndc.z - 0.002);
        }
    }
    return sum / 9.0;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    let spacing = max(globals.params.w, 1e-3);
    let coord = in.world.xz / spacing;
    let width = max(fwidth(coord), vec2<f32>(1e-5));
    let g = abs(fract(coord - 0.5) - 0.5) / width;
    let line = 1.0 - min(min(g.x, g.y), 1.0);
    let lit = lit_fraction(in.world);
    let diffuse = max(globals.light_dir.y, 0.0);
    var color = globals.ground.rgb * (0.45 + 0.55 * diffuse * lit);
    color = mix(color, color * 0.72, line);
    let distance = length(in.world - globals.eye.xyz);
    let fade = smoothstep(HALF_SIZE * 0.25, HALF_SIZE * 0.9, distance);
    color = mix(color, globals.sky.rgb, fade);
    if globals.params.x > 0.5 {
        color = encode_srgb(clamp(color, vec3<f32>(0.0), vec3<f32>(1.0)));
    }
    return vec4<f32>(color, 1.0);
}
