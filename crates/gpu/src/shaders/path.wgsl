// One SGM path direction `(dx, dy)`, added into `total`. One invocation per scan line: it
// walks the line from where it enters the image, keeping the previous pixel's `L_r` in its
// own row of `line_state`, and computes for each pixel p and disparity k
//
//   L_r(p, k) = C(p, k) + min(L(p-r, k), L(p-r, k-1) + P1, L(p-r, k+1) + P1,
//                             min_i L(p-r, i) + P2) - min_i L(p-r, i)
//
// with L_r(p, k) = C(p, k) where p - r leaves the image: stereo's `reference_aggregate`.
// Each pixel is on exactly one line of a direction, so `total[...] +=` does not race.

struct Path {
    dx: i32,
    dy: i32,
    lines: u32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<uniform> R: Path;
@group(0) @binding(2) var<storage, read> cost: array<u32>;
@group(0) @binding(3) var<storage, read_write> total: array<u32>;
@group(0) @binding(4) var<storage, read_write> line_state: array<u32>;

@compute @workgroup_size(64, 1, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let line = id.x;
    if (line >= R.lines) {
        return;
    }
    let w = i32(P.width);
    let h = i32(P.height);
    let nd = P.ndisp;
    // Where the line enters: a path with a vertical step enters along its first row (the
    // first `width` lines), then along its first column (the rows not yet covered).
    let xs = select(0, w - 1, R.dx < 0);
    let ys = select(0, h - 1, R.dy < 0);
    var x: i32;
    var y: i32;
    if (R.dy != 0 && line < P.width) {
        x = i32(line);
        y = ys;
    } else {
        var j = i32(line);
        if (R.dy != 0) {
            j = j - w + 1;
        }
        x = xs;
        y = select(j, h - 1 - j, R.dy < 0);
    }
    let s = line * nd;
    // The first pixel: L = C.
    var at = u32(y * w + x) * nd;
    var prev_min = 0xffffffffu;
    for (var k = 0u; k < nd; k++) {
        let c = cost[at + k];
        line_state[s + k] = c;
        total[at + k] += c;
        prev_min = min(prev_min, c);
    }
    x += R.dx;
    y += R.dy;
    loop {
        if (x < 0 || x >= w || y < 0 || y >= h) {
            break;
        }
        at = u32(y * w + x) * nd;
        var new_min = 0xffffffffu;
        // L(p-r, k-1) before its slot was overwritten with L(p, k-1).
        var below = 0u;
        for (var k = 0u; k < nd; k++) {
            let here = line_state[s + k];
            var best = min(here, prev_min + P.p2);
            if (k > 0u) {
                best = min(best, below + P.p1);
            }
            if (k + 1u < nd) {
                best = min(best, line_state[s + k + 1u] + P.p1);
            }
            let l = cost[at + k] + best - prev_min;
            below = here;
            line_state[s + k] = l;
            total[at + k] += l;
            new_min = min(new_min, l);
        }
        prev_min = new_min;
        x += R.dx;
        y += R.dy;
    }
}
