// The dense mode's first pass: for every pixel and disparity, the per-pixel cost summed
// down the window's rows (clipped at the top and bottom), `cols[y][x][k]`, where the right
// pixel `x - d` exists. With `dense_rows.wgsl` this is the CPU's column sums then row sums
// (stereo's `aggregate::dense`), whose sum is exact in integers whatever the order.
// Per-pixel costs as stereo's `reference::pixel` (`pixel.wgsl`).

@group(0) @binding(0) var<uniform> P: Params;
// (Bindings 1 and 2, the pixels and the census codes, and `pixel_cost`: `pixel.wgsl`.)
@group(0) @binding(3) var<storage, read_write> cols: array<u32>;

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
