// Per-pixel costs of the dense and grid modes, as stereo's `reference::pixel` (prepended to
// `dense_cols.wgsl` and `grid_cost.wgsl` after `common.wgsl`): the census Hamming distance,
// or the absolute (SAD) or squared (SSD) difference of grey values or of their x-Sobel
// responses. Integers throughout: an SSD window of 63x63 sums at most 3969 x 255^2, below
// 2^32, as the CPU's `u32` sums.

// Both images' bytes, four to a word: left at byte 0, right at byte width * height.
@group(0) @binding(1) var<storage, read> pixels: array<u32>;
// Both images' census codes (`census.wgsl`), where the cost is census.
@group(0) @binding(2) var<storage, read> codes: array<vec2<u32>>;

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

// The cost between left `(xl, y)` and right `(xr, y)`.
fn pixel_cost(xl: u32, xr: u32, y: u32) -> u32 {
    let right = P.width * P.height;
    if (P.cost == 0u) {
        let v = codes[y * P.width + xl] ^ codes[right + y * P.width + xr];
        return countOneBits(v.x) + countOneBits(v.y);
    }
    var a: i32;
    var b: i32;
    if (P.sobel == 0u) {
        a = px(0u, i32(xl), i32(y));
        b = px(right, i32(xr), i32(y));
    } else {
        a = sobel(0u, i32(xl), i32(y));
        b = sobel(right, i32(xr), i32(y));
    }
    let d = u32(abs(a - b));
    if (P.cost == 2u) {
        return d * d;
    }
    return d;
}
