//! Small material test scenes written by `sinew gen-assets` as self-contained `.gltf` files
//! (buffers and PNG images as data URIs): an alpha-masked quad, two blended quads, and
//! normal-mapped quads. Each is made of unit quads facing +Z, so the tests that draw them can
//! say by hand which pixels must be holes, which colour a blend must give, and which way a
//! normal map must turn the shading.

use glam::{Vec2, Vec3, Vec4};
use serde_json::{Value, json};

/// One quad to write: its placement, size, material and whether it carries TANGENTs.
struct Quad {
    center: Vec3,
    half: f32,
    material: usize,
    tangents: bool,
}

fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for i in 0..4 {
            if i <= c.len() {
                out.push(T[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn png(width: u32, height: u32, rgba: &[u8]) -> anyhow::Result<String> {
    let mut bytes = Vec::new();
    image::write_buffer_with_format(
        &mut std::io::Cursor::new(&mut bytes),
        rgba,
        width,
        height,
        image::ExtendedColorType::Rgba8,
        image::ImageFormat::Png,
    )?;
    Ok(format!("data:image/png;base64,{}", base64(&bytes)))
}

/// A `.gltf` of `quads` (one mesh and node each, in order) with `materials`, `textures`
/// (image index, sampler index), `images` (PNG data URIs) and `samplers`.
fn scene(
    quads: &[Quad],
    materials: Vec<Value>,
    textures: Vec<Value>,
    images: Vec<String>,
    samplers: Vec<Value>,
) -> anyhow::Result<Vec<u8>> {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut push = |bin: &mut Vec<u8>,
                    data: &[u8],
                    count: usize,
                    ty: &str,
                    ct: u32,
                    minmax: Option<(Vec3, Vec3)>| {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len()}));
        bin.extend_from_slice(data);
        let mut a =
            json!({"bufferView": views.len() - 1, "componentType": ct, "count": count, "type": ty});
        if let Some((lo, hi)) = minmax {
            a["min"] = json!(lo.to_array());
            a["max"] = json!(hi.to_array());
        }
        accessors.push(a);
        accessors.len() - 1
    };
    let f32s = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let mut meshes = Vec::new();
    let mut nodes = Vec::new();
    for (i, q) in quads.iter().enumerate() {
        let corners = [
            Vec2::new(-1.0, -1.0),
            Vec2::new(1.0, -1.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(-1.0, 1.0),
        ];
        let pos: Vec<f32> = corners
            .iter()
            .flat_map(|c| (q.center + (*c * q.half).extend(0.0)).to_array())
            .collect();
        // u along +x, v down the image (glTF: v = 0 at the image's top row).
        let uv: Vec<f32> = corners
            .iter()
            .flat_map(|c| [(c.x + 1.0) * 0.5, (1.0 - c.y) * 0.5])
            .collect();
        let nrm: Vec<f32> = (0..4).flat_map(|_| [0.0, 0.0, 1.0]).collect();
        let tan: Vec<f32> = (0..4)
            .flat_map(|_| Vec4::new(1.0, 0.0, 0.0, 1.0).to_array())
            .collect();
        let idx: Vec<u8> = [0u16, 1, 2, 0, 2, 3]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let lo = q.center - Vec3::new(q.half, q.half, 0.0);
        let hi = q.center + Vec3::new(q.half, q.half, 0.0);
        let p = push(&mut bin, &f32s(&pos), 4, "VEC3", 5126, Some((lo, hi)));
        let n = push(&mut bin, &f32s(&nrm), 4, "VEC3", 5126, None);
        let t = push(&mut bin, &f32s(&uv), 4, "VEC2", 5126, None);
        let ix = push(&mut bin, &idx, 6, "SCALAR", 5123, None);
        let mut attributes = json!({"POSITION": p, "NORMAL": n, "TEXCOORD_0": t});
        if q.tangents {
            attributes["TANGENT"] = json!(push(&mut bin, &f32s(&tan), 4, "VEC4", 5126, None));
        }
        meshes.push(json!({"name": format!("quad{i}"), "primitives": [{"attributes": attributes, "indices": ix, "material": q.material}]}));
        nodes.push(json!({"name": format!("quad{i}"), "mesh": i}));
    }
    let doc = json!({
        "asset": {"version": "2.0", "generator": "sinew gen-assets"},
        "scene": 0,
        "scenes": [{"nodes": (0..quads.len()).collect::<Vec<_>>()}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "textures": textures,
        "images": images.into_iter().map(|uri| json!({"uri": uri})).collect::<Vec<_>>(),
        "samplers": samplers,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len(), "uri": format!("data:application/octet-stream;base64,{}", base64(&bin))}],
    });
    Ok(serde_json::to_vec_pretty(&doc)?)
}

/// Alpha values of the mask quad's 2×2 texture (row-major from the top): with cutoff 0.5 the
/// top-left (100/255) and bottom-right (0) cells are holes, top-right (160/255) and
/// bottom-left (255) stay.
pub const MASK_ALPHA: [u8; 4] = [100, 160, 255, 0];
/// Alpha cutoff of the mask material.
pub const MASK_CUTOFF: f32 = 0.5;

/// `alpha_mask.gltf`: one double-sided 2×2 quad at the origin, MASK, nearest-sampled 2×2
/// texture with [`MASK_ALPHA`].
pub fn alpha_mask() -> anyhow::Result<Vec<u8>> {
    let rgba: Vec<u8> = MASK_ALPHA
        .iter()
        .flat_map(|&a| [230, 230, 230, a])
        .collect();
    scene(
        &[Quad {
            center: Vec3::ZERO,
            half: 1.0,
            material: 0,
            tangents: false,
        }],
        vec![
            json!({"name": "mask", "alphaMode": "MASK", "alphaCutoff": MASK_CUTOFF, "doubleSided": true,
            "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.0}}),
        ],
        vec![json!({"source": 0, "sampler": 0})],
        vec![png(2, 2, &rgba)?],
        vec![json!({"magFilter": 9728, "minFilter": 9728, "wrapS": 33071, "wrapT": 33071})],
    )
}

/// `alpha_blend.gltf`: a red quad at z = 0.5 listed first, then a blue one at z = -0.5, both
/// BLEND with alpha 0.5, double-sided. Seen from +Z the red one is in front.
pub fn alpha_blend() -> anyhow::Result<Vec<u8>> {
    let m = |name: &str, c: [f32; 4]| {
        json!({"name": name, "alphaMode": "BLEND", "doubleSided": true,
            "pbrMetallicRoughness": {"baseColorFactor": c, "metallicFactor": 0.0}})
    };
    scene(
        &[
            Quad {
                center: Vec3::new(0.0, 0.0, 0.5),
                half: 1.0,
                material: 0,
                tangents: false,
            },
            Quad {
                center: Vec3::new(0.0, 0.0, -0.5),
                half: 1.0,
                material: 1,
                tangents: false,
            },
        ],
        vec![
            m("red", [1.0, 0.0, 0.0, 0.5]),
            m("blue", [0.0, 0.0, 1.0, 0.5]),
        ],
        vec![],
        vec![],
        vec![],
    )
}

/// The tangent-space normal of the normal map (tilted towards +u = +x): bytes (204, 128, 230).
pub const NORMAL_TILT: [u8; 3] = [204, 128, 230];

/// `normal_map.gltf`: three white quads side by side at x = -2.2, 0, 2.2: the left one has a
/// normal map tilting its normal towards +x (with TANGENTs in the file), the middle one none,
/// the right one the same map mirrored (u runs towards -x on the image: its texel tilts
/// towards -x) and no TANGENTs (generated at load).
pub fn normal_map() -> anyhow::Result<Vec<u8>> {
    let plus: Vec<u8> = (0..4)
        .flat_map(|_| [NORMAL_TILT[0], NORMAL_TILT[1], NORMAL_TILT[2], 255])
        .collect();
    let minus: Vec<u8> = (0..4)
        .flat_map(|_| [255 - NORMAL_TILT[0], NORMAL_TILT[1], NORMAL_TILT[2], 255])
        .collect();
    let m = |name: &str, normal: Option<usize>| {
        let mut v = json!({"name": name, "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 1.0}});
        if let Some(t) = normal {
            v["normalTexture"] = json!({"index": t});
        }
        v
    };
    scene(
        &[
            Quad {
                center: Vec3::new(-2.2, 0.0, 0.0),
                half: 1.0,
                material: 0,
                tangents: true,
            },
            Quad {
                center: Vec3::ZERO,
                half: 1.0,
                material: 1,
                tangents: false,
            },
            Quad {
                center: Vec3::new(2.2, 0.0, 0.0),
                half: 1.0,
                material: 2,
                tangents: false,
            },
        ],
        vec![
            m("tilt_plus_x", Some(0)),
            m("flat", None),
            m("tilt_minus_x", Some(1)),
        ],
        vec![json!({"source": 0}), json!({"source": 1})],
        vec![png(2, 2, &plus)?, png(2, 2, &minus)?],
        vec![],
    )
}

/// The material scenes: (file name, bytes).
pub fn generate() -> anyhow::Result<Vec<(&'static str, Vec<u8>)>> {
    Ok(vec![
        ("alpha_mask.gltf", alpha_mask()?),
        ("alpha_blend.gltf", alpha_blend()?),
        ("normal_map.gltf", normal_map()?),
    ])
}

#[cfg(test)]
mod tests {
    #[test]
    fn base64_matches_known_values() {
        assert_eq!(super::base64(b""), "");
        assert_eq!(super::base64(b"f"), "Zg==");
        assert_eq!(super::base64(b"fo"), "Zm8=");
        assert_eq!(super::base64(b"foobar"), "Zm9vYmFy");
    }
}
