// Skinned characters: linear-blend skinning in the vertex shader, a directional light with a
// sky/ground ambient term, and a depth-only entry point for the shadow map.

struct Globals {
    view_proj: mat4x4<f32>,
    light_view_proj: mat4x4<f32>,
    // xyz: unit direction towards the light.
    light_dir: vec4<f32>,
    eye: vec4<f32>,
    sky: vec4<f32>,
    ground: vec4<f32>,
    // x: 1 to encode sRGB here (the target is not sRGB), y: 1 when shadows are on,
    // z: one texel of the shadow map in uv, w: grid spacing in metres.
    params: vec4<f32>,
};

// The palette is a uniform array, not a storage buffer, so that WebGL2-class adapters (the GL
// fallback) can run this shader. 128 joints = 8 KiB.
struct Instance {
    // Linear RGB and alpha.
    color: vec4<f32>,
    joints: array<mat4x4<f32>, 128>,
};

@group(0) @binding(0) var<uniform> globals: Globals;
@group(1) @binding(0) var<uniform> instance: Instance;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) joints: vec4<u32>,
    @location(3) weights: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
};

fn skin_matrix(v: VertexIn) -> mat4x4<f32> {
    return instance.joints[v.joints.x] * v.weights.x
        + instance.joints[v.joints.y] * v.weights.y
        + instance.joints[v.joints.z] * v.weights.z
        + instance.joints[v.joints.w] * v.weights.w;
}

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    let m = skin_matrix(v);
    let world = m * vec4<f32>(v.position, 1.0);
    var out: VertexOut;
    out.clip = globals.view_proj * world;
    out.world = world.xyz;
    // The palette is rigid (rotation and translation, possibly uniform scale), so its upper 3x3
    // carries normals without an inverse transpose.
    out.normal = (m * vec4<f32>(v.normal, 0.0)).xyz;
    return out;
}

@vertex
fn vs_shadow(v: VertexIn) -> @builtin(position) vec4<f32> {
    return globals.light_view_proj * (skin_matrix(v) * vec4<f32>(v.position, 1.0));
}

fn encode_srgb(c: vec3<f32>) -> vec3<f32> {
    let lo = c * 12.92;
    let hi = 1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(hi, lo, c <= vec3<f32>(0.0031308));
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    let n = normalize(in.normal);
    let l = globals.light_dir.xyz;
    let v = normalize(globals.eye.xyz - in.world);
    let diffuse = max(dot(n, l), 0.0);
    let ambient = mix(globals.ground.rgb * 0.5, globals.sky.rgb, n.y * 0.5 + 0.5);
    let h = normalize(l + v);
    let specular = pow(max(dot(n, h), 0.0), 32.0) * 0.12;
    // A soft rim keeps silhouettes readable against the floor.
    let rim = pow(1.0 - max(dot(n, v), 0.0), 3.0) * 0.12;
    let base = instance.color.rgb;
    var color = base * (0.38 * ambient + 0.72 * diffuse) + vec3<f32>(specular + rim * 0.5);
    if globals.params.x > 0.5 {
        color = encode_srgb(clamp(color, vec3<f32>(0.0), vec3<f32>(1.0)));
    }
    return vec4<f32>(color, instance.color.a);
}
