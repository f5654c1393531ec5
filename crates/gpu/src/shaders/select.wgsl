// Winner selection on the aggregated volume, one invocation per pixel or grid block, as stereo's
// `select` and the reference: the texture test, winner-take-all (ties to the smallest
// disparity), the uniqueness rule, the sub-pixel fit's integer terms and the left-right
// check. Out per cell: (k | VALID or 0, numerator, denominator) of the fit; the host divides.

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> pixels: array<u32>;
@group(0) @binding(2) var<storage, read> total: array<u32>;
// For each window area a: the least x-gradient sum that is textured, ceil(T * a).
@group(0) @binding(3) var<storage, read> texture_min: array<u32>;
@group(0) @binding(4) var<storage, read_write> out: array<u32>;

const VALID: u32 = 0x80000000u;

fn left_px(x: i32, y: u32) -> u32 {
    let cx = u32(clamp(x, 0, i32(P.width) - 1));
    let i = y * P.width + cx;
    return (pixels[i >> 2u] >> ((i & 3u) * 8u)) & 0xffu;
}

// `a * b` in 64 bits, `(low word, high word)`, from 16-bit halves (WGSL has no `u64`).
fn wide_mul(a: u32, b: u32) -> vec2<u32> {
    let a0 = a & 0xffffu;
    let a1 = a >> 16u;
    let b0 = b & 0xffffu;
    let b1 = b >> 16u;
    let p00 = a0 * b0;
    let p01 = a0 * b1;
    let p10 = a1 * b0;
    // Below 3 x 2^16: no carry lost.
    let mid = (p00 >> 16u) + (p01 & 0xffffu) + (p10 & 0xffffu);
    let lo = (p00 & 0xffffu) | (mid << 16u);
    let hi = a1 * b1 + (p01 >> 16u) + (p10 >> 16u) + (mid >> 16u);
    return vec2<u32>(lo, hi);
}

fn wide_less(a: vec2<u32>, b: vec2<u32>) -> bool {
    return a.y < b.y || (a.y == b.y && a.x < b.x);
}

// Whether the window `x0..x1 x y0..y1` (half-open) has texture: its sum of left x-gradients
// `|L(x + 1) - L(x - 1)|` (the edge replicated) reaches the threshold for its area.
fn textured(x0: u32, x1: u32, y0: u32, y1: u32) -> bool {
    if (P.texture_on == 0u) {
        return true;
    }
    var g = 0u;
    for (var yy = y0; yy < y1; yy++) {
        for (var xx = x0; xx < x1; xx++) {
            let a = left_px(i32(xx) + 1, yy);
            let b = left_px(i32(xx) - 1, yy);
            g += max(a, b) - min(a, b);
        }
    }
    return g >= texture_min[(x1 - x0) * (y1 - y0)];
}

// One invocation per pixel (dense, SGM) or per block (grid, `P.block > 0`): the cell whose
// curve is `total[cell * ndisp ..]` and whose result is `out[cell * 3 ..]`.
@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let x = id.x;
    let y = id.y;
    let nd = P.ndisp;
    // The cell's window (the texture test's) and its left column, which bounds the search:
    // `k <= x0 - dmin` (a pixel's window starts at `x - radius`; a block at its own left).
    var x0: u32;
    var x1: u32;
    var y0: u32;
    var y1: u32;
    var cell: u32;
    if (P.block == 0u) {
        if (x >= P.width || y >= P.height) {
            return;
        }
        let r = P.radius;
        cell = y * P.width + x;
        x0 = select(0u, x - r, x >= r);
        x1 = min(x + r, P.width - 1u) + 1u;
        y0 = select(0u, y - r, y >= r);
        y1 = min(y + r, P.height - 1u) + 1u;
    } else {
        if (x >= P.blocks_w || y >= P.blocks_h) {
            return;
        }
        let n = P.block;
        cell = y * P.blocks_w + x;
        x0 = x * n;
        x1 = min(x0 + n, P.width);
        y0 = y * n;
        y1 = min(y0 + n, P.height);
    }
    let o = cell * 3u;
    out[o] = 0u;
    out[o + 1u] = 0u;
    out[o + 2u] = 0u;
    // Invalid where not even the first disparity fits (a pixel: `x < dmin + radius`).
    if (x0 < P.dmin || (P.block == 0u && x < P.dmin + P.radius) || !textured(x0, x1, y0, y1)) {
        return;
    }
    let last = min(x0 - P.dmin, nd - 1u);
    let at = cell * nd;
    var k1 = 0u;
    var c1 = total[at];
    for (var k = 1u; k <= last; k++) {
        let c = total[at + k];
        if (c < c1) {
            c1 = c;
            k1 = k;
        }
    }
    if (P.uniqueness > 0u) {
        for (var k = 0u; k <= last; k++) {
            let c = total[at + k];
            let far = max(k, k1) - min(k, k1) > 1u;
            // In 64 bits, as the CPU's: an SSD window sum times 100 passes 2^32.
            if (far && wide_less(wide_mul(c, 100u - P.uniqueness), wide_mul(c1, 100u))) {
                return;
            }
        }
    }
    var num = 0i;
    var den = 0i;
    if (P.subpixel != 0u && k1 > 0u && k1 + 1u < nd && k1 + 1u <= last) {
        let c0 = i32(total[at + k1 - 1u]);
        let c2 = i32(total[at + k1 + 1u]);
        let cc = i32(c1);
        num = c0 - c2;
        if (P.subpixel == 1u) {
            den = c0 + c2 - 2 * cc;
        } else {
            den = max(c0, c2) - cc;
        }
        if (den <= 0) {
            num = 0;
            den = 0;
        }
    }
    // (The grid mode has no left-right check: stereo refuses the setting there.)
    if (P.lr_on != 0u && P.block == 0u) {
        // The right pixel's own winner over the left pixels that see it. Each of them has
        // searched its `kk` (stereo skips unsearched costs): `xl >= dmin + r + kk` is
        // `xr >= r`, which holds as `k1 <= x - dmin - r`.
        let xr = x - P.dmin - k1;
        var found = false;
        var best_c = 0u;
        var best_k = 0u;
        for (var kk = 0u; kk < nd; kk++) {
            let xl = xr + P.dmin + kk;
            if (xl >= P.width) {
                break;
            }
            let c = total[(y * P.width + xl) * nd + kk];
            if (!found || c < best_c) {
                found = true;
                best_c = c;
                best_k = kk;
            }
        }
        if (!found || max(best_k, k1) - min(best_k, k1) > P.lr_tol) {
            return;
        }
    }
    out[o] = k1 | VALID;
    out[o + 1u] = bitcast<u32>(num);
    out[o + 2u] = bitcast<u32>(den);
}
