// The SGM cost volume `[y][x][k]`: the census Hamming distance summed over the window
// (clipped at the top, bottom and right), normalised as stereo's `sgm_normalise`:
// `min(63, floor(63 c / (bits * area)))`, 63 where the disparity is not searched
// (`dmin + k + radius > x`, so the right window stays inside the right image).

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> codes: array<vec2<u32>>;
@group(0) @binding(2) var<storage, read_write> cost: array<u32>;

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let x = id.x;
    let y = id.y;
    if (x >= P.width || y >= P.height) {
        return;
    }
    let r = P.radius;
    let at = (y * P.width + x) * P.ndisp;
    let right = P.width * P.height;
    let y0 = select(0u, y - r, y >= r);
    let y1 = min(y + r, P.height - 1u) + 1u;
    let x1 = min(x + r, P.width - 1u) + 1u;
    for (var k = 0u; k < P.ndisp; k++) {
        let d = P.dmin + k;
        if (d + r > x) {
            cost[at + k] = SGM_MAX_COST;
            continue;
        }
        let x0 = x - r;
        var c = 0u;
        for (var yy = y0; yy < y1; yy++) {
            for (var xx = x0; xx < x1; xx++) {
                let a = codes[yy * P.width + xx];
                let b = codes[right + yy * P.width + xx - d];
                let v = a ^ b;
                c += countOneBits(v.x) + countOneBits(v.y);
            }
        }
        let area = (x1 - x0) * (y1 - y0);
        // A census window of one pixel has no bits and every cost is 0, whatever the
        // divisor (stereo's is then its ZNCC scale): any non-zero one will do.
        let full = max(P.bits * area, 1u);
        cost[at + k] = min(SGM_MAX_COST, c * SGM_MAX_COST / full);
    }
}
