// The dense mode's first pass: for every pixel and disparity, the per-pixel cost summed
// down the window's rows (clipped at the top and bottom), `cols[y][x][k]`, where the right
// pixel `x - d` exists. With `dense_rows.wgsl` this is the CPU's column sums then row sums
// (stereo's `aggregate::dense`), whose sum is exact in integers whatever the order.
// Per-pixel costs as stereo's `reference::pixel`: census Hamming distance, or the absolute
// difference of grey values or of their x-Sobel responses.

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> pixels: array<u32>;
@group(0) @binding(2) var<storage, read> codes: array<vec2<u32>>;
@group(0) @binding(3) var<storage, read_write> cols: array<u32>;

// Byte `(x, y)` of image `base` (0 left, width * height right), the edge replicated.
fn px(base: u32, x: i32, y: i32) -> i32 {
    let cx = u32(clamp(x, 0, i32(P.width) - 1));
    let cy = u32(clamp(y, 0, i32(P.height) - 1));
    let i = base + cy * P.width + cx;
    return i32((pixels[i >> 2u] >> ((i & 3u) * 8u)) & 0xffu);
}

// stereo's x-Sobel prefilter: the response clipped to +-31, offset by 31.
fn sobel(base: u32, x: i32, y: i32) -> i32 {
    let s = (px(base, x + 1, y - 1) - px(base, x - 1, y - 1))
        + 2 * (px(base, x + 1, y) - px(base, x - 1, y))
        + (px(base, x + 1, y + 1) - px(base, x - 1, y + 1));
    return clamp(s, -31, 31) + 31;
}

fn pixel_cost(xl: u32, xr: u32, y: u32) -> u32 {
    let right = P.width * P.height;
    if (P.dense_cost == 0u) {
        let v = codes[y * P.width + xl] ^ codes[right + y * P.width + xr];
        return countOneBits(v.x) + countOneBits(v.y);
    }
    var a: i32;
    var b: i32;
    if (P.dense_cost == 1u) {
        a = px(0u, i32(xl), i32(y));
        b = px(right, i32(xr), i32(y));
    } else {
        a = sobel(0u, i32(xl), i32(y));
        b = sobel(right, i32(xr), i32(y));
    }
    return u32(abs(a - b));
}

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let x = id.x;
    let y = id.y;
    let k = id.z;
    if (x >= P.width || y >= P.height || k >= P.ndisp) {
        return;
    }
    let at = (y * P.width + x) * P.ndisp + k;
    let d = P.dmin + k;
    if (d > x) {
        cols[at] = 0u;
        return;
    }
    let r = P.radius;
    let y0 = select(0u, y - r, y >= r);
    let y1 = min(y + r, P.height - 1u) + 1u;
    var c = 0u;
    for (var yy = y0; yy < y1; yy++) {
        c += pixel_cost(x, x - d, yy);
    }
    cols[at] = c;
}
