// The dense mode's second pass: the column sums of `dense_cols.wgsl` summed along the
// window's columns (clipped at the right), the window cost `total[y][x][k]` that
// `select.wgsl` reads, as stereo's dense aggregation: searched only where the right window
// stays inside the right image (`dmin + k + radius <= x`, the left-edge clamp), else
// UNSEARCHED (never read by the select stage, which stops at the last searched disparity).

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> cols: array<u32>;
@group(0) @binding(2) var<storage, read_write> total: array<u32>;

const UNSEARCHED: u32 = 0xffffffffu;

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let x = id.x;
    let y = id.y;
    let k = id.z;
    if (x >= P.width || y >= P.height || k >= P.ndisp) {
        return;
    }
    let nd = P.ndisp;
    let at = (y * P.width + x) * nd + k;
    let r = P.radius;
    if (P.dmin + k + r > x) {
        total[at] = UNSEARCHED;
        return;
    }
    let x1 = min(x + r, P.width - 1u) + 1u;
    var c = 0u;
    for (var xx = x - r; xx < x1; xx++) {
        c += cols[(y * P.width + xx) * nd + k];
    }
    total[at] = c;
}
