// GPU image warp (`sinew_gpu::GpuImageWarp`): the deformed MLS grid (from the warp stage of a
// `DeformBatch`) rasterised into an RGBA target, each covered pixel centre sampling the source
// image at the same barycentric point of the rest grid — the rule of
// `sinew_deform::warp::ImageWarp`:
// - image pixel (x, y) has its centre at the integer point (x, y); it is framebuffer pixel
//   (x, y), whose centre the rasteriser sees at (x + ½, y + ½), so vertices are shifted by ½;
// - coverage is the rasteriser's top-left rule (the CPU's half-open rule, up to the GPU's
//   sub-pixel snapping); primitives in grid order, so where the grid folds the later wins;
// - the rest position (interpolated linearly, the CPU's affine map of the triangle) is clamped
//   to [0, W−1] × [0, H−1] and sampled bilinearly with the CPU's 8-bit fixed-point weights
//   from texels read exactly (`textureLoad` of an Rgba8Uint texture, no hardware filtering);
// - pixels no triangle covers keep the clear colour, transparent black.

struct ImageParams {
    // Image width and height in pixels.
    size: vec2<f32>,
    _pad: vec2<f32>,
}

@group(0) @binding(0) var source: texture_2d<u32>;
@group(0) @binding(1) var<uniform> image: ImageParams;

struct RasterOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) @interpolate(linear) rest: vec2<f32>,
}

@vertex
fn vs_main(@location(0) deformed: vec4<f32>, @location(1) rest: vec2<f32>) -> RasterOut {
    var out: RasterOut;
    let p = (deformed.xy + vec2<f32>(0.5)) / image.size;
    out.clip = vec4<f32>(p.x * 2.0 - 1.0, 1.0 - p.y * 2.0, 0.0, 1.0);
    out.rest = rest;
    return out;
}

@fragment
fn fs_main(in: RasterOut) -> @location(0) vec4<f32> {
    let hi = image.size - vec2<f32>(1.0);
    let s = clamp(in.rest, vec2<f32>(0.0), hi);
    let p0 = vec2<u32>(s);
    let p1 = min(p0 + vec2<u32>(1u), vec2<u32>(hi));
    let f = vec2<u32>((s - vec2<f32>(p0)) * 256.0);
    let p00 = textureLoad(source, vec2<u32>(p0.x, p0.y), 0);
    let p10 = textureLoad(source, vec2<u32>(p1.x, p0.y), 0);
    let p01 = textureLoad(source, vec2<u32>(p0.x, p1.y), 0);
    let p11 = textureLoad(source, vec2<u32>(p1.x, p1.y), 0);
    let top = p00 * (256u - f.x) + p10 * f.x;
    let bot = p01 * (256u - f.x) + p11 * f.x;
    let o = (top * (256u - f.y) + bot * f.y + vec4<u32>(32768u)) >> vec4<u32>(16u);
    // Exact in an Rgba8Unorm target: k / 255 converts back to k.
    return vec4<f32>(o) / 255.0;
}
