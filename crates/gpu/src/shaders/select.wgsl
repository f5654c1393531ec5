// Winner selection on the aggregated volume, one invocation per pixel, as stereo's
// `select` and the reference: the texture test, winner-take-all (ties to the smallest
// disparity), the uniqueness rule, the sub-pixel fit's integer terms and the left-right
// check. Out per pixel: (k | VALID or 0, numerator, denominator) of the fit; the host divides.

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

fn textured(x: u32, y: u32) -> bool {
    if (P.texture_on == 0u) {
        return true;
    }
    let r = P.radius;
    let y0 = select(0u, y - r, y >= r);
    let y1 = min(y + r, P.height - 1u) + 1u;
    let x0 = x - r;
    let x1 = min(x + r, P.width - 1u) + 1u;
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

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let x = id.x;
    let y = id.y;
    if (x >= P.width || y >= P.height) {
        return;
    }
    let o = (y * P.width + x) * 3u;
    out[o] = 0u;
    out[o + 1u] = 0u;
    out[o + 2u] = 0u;
    let r = P.radius;
    let nd = P.ndisp;
    // Searched: k <= x - dmin - r.
    if (x < P.dmin + r || !textured(x, y)) {
        return;
    }
    let last = min(x - P.dmin - r, nd - 1u);
    let at = (y * P.width + x) * nd;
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
            if (far && c * (100u - P.uniqueness) < c1 * 100u) {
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
    if (P.lr_on != 0u) {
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
