// Census transform of both images: one invocation per pixel and image (z = 0 left, 1 right).
// A neighbour darker than the centre sets its bit, row-major with the centre skipped, as
// stereo's census; borders replicate the edge pixel. Codes are 64-bit: (low word, high word).

@group(0) @binding(0) var<uniform> P: Params;
// Both images' bytes, four to a word: left at byte 0, right at byte width * height.
@group(0) @binding(1) var<storage, read> pixels: array<u32>;
@group(0) @binding(2) var<storage, read_write> codes: array<vec2<u32>>;

fn px(base: u32, x: i32, y: i32) -> u32 {
    let cx = u32(clamp(x, 0, i32(P.width) - 1));
    let cy = u32(clamp(y, 0, i32(P.height) - 1));
    let i = base + cy * P.width + cx;
    return (pixels[i >> 2u] >> ((i & 3u) * 8u)) & 0xffu;
}

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= P.width || id.y >= P.height) {
        return;
    }
    let base = id.z * P.width * P.height;
    let x = i32(id.x);
    let y = i32(id.y);
    let c = px(base, x, y);
    let rx = i32(P.census_rx);
    let ry = i32(P.census_ry);
    var lo = 0u;
    var hi = 0u;
    for (var dy = -ry; dy <= ry; dy++) {
        for (var dx = -rx; dx <= rx; dx++) {
            if (dx == 0 && dy == 0) {
                continue;
            }
            let bit = select(0u, 1u, px(base, x + dx, y + dy) < c);
            hi = (hi << 1u) | (lo >> 31u);
            lo = (lo << 1u) | bit;
        }
    }
    codes[base + id.y * P.width + id.x] = vec2<u32>(lo, hi);
}
