#!/usr/bin/env python3
"""Writes the hostile-input corpus that tests/hostile.rs runs the real binary on.

Every file here is small and hand-built to break one rule of a reader; hostile.rs lists
what each must give (exit status, the file and field named). Run from this folder:
`python3 make_corpus.py` (the files are committed; rerun only to change them).
The `fuzz-*.glb` files are not made here: they are inputs the `mesh` fuzz target found,
kept byte for byte.
"""
import json, struct, zlib

def lfz(slabs, meta=(), fix_crc=True):
    """An .lfz: slabs = [(uv_plane, st_plane, counts, codec, [chunk bytes or (offset,len)])].
    Chunks given as (stored, raw) are laid out after the header; (offset, len, crc_stored,
    crc_raw) entries point into the payload that follows the header (to alias)."""
    def s(b): return struct.pack('<I', len(b)) + b
    def plane(p):
        o, a, b, inf = p
        return struct.pack('<9f', *o, *a, *b) + bytes([inf])
    def header(offsets):
        h = s(b'hostile') + struct.pack('<I', len(meta))
        for k, v in meta: h += s(k.encode()) + s(v.encode())
        h += struct.pack('<I', len(slabs))
        i = 0
        for uv, st, counts, codec, chunks in slabs:
            h += plane(uv) + plane(st) + struct.pack('<4I', *counts) + bytes([1, codec]) + s(b'')
            h += struct.pack('<I', len(chunks))
            for c in chunks:
                off, ln, crc_s, crc_r = offsets[i]; i += 1
                h += struct.pack('<QQII', off, ln, crc_s, crc_r)
        return h
    n = sum(len(sl[4]) for sl in slabs)
    h0 = header([(0, 0, 0, 0)] * n)
    base = 16 + len(h0) + 4
    payload = b''
    offsets = []
    for _, _, counts, _, chunks in slabs:
        for c in chunks:
            if len(c) == 4:
                offsets.append((base + c[0], c[1], c[2], c[3]))
            else:
                data, raw = c
                offsets.append((base + len(payload), len(data), zlib.crc32(data), zlib.crc32(raw)))
                payload += data
    h = header(offsets)
    return b'\x89LFZ\r\n\x1a\n' + struct.pack('<HHI', 1, 0, len(h)) + h + struct.pack('<I', zlib.crc32(h)) + payload

UV = ((0, 0, 0), (1, 0, 0), (0, 1, 0), 0)
ST = ((-1, -1, 1), (3, 0, 0), (0, 3, 0), 0)

def zstd_frame(raw):
    """A zstd frame holding `raw` as one raw block (no compression needed)."""
    # magic, frame header: FHD = single segment (0x20) + 4-byte content size (0x80) -> 0xA0
    fhd = 0xA0
    out = struct.pack('<I', 0xFD2FB528) + bytes([fhd]) + struct.pack('<I', len(raw))
    # raw blocks of at most 128 KiB
    for i in range(0, len(raw), 1 << 17):
        part = raw[i:i + (1 << 17)]
        last = 1 if i + (1 << 17) >= len(raw) else 0
        bh = (len(part) << 3) | (0 << 1) | last
        out += struct.pack('<I', bh)[:3] + part
    return out

def rle_frame(n, byte=0):
    """A zstd frame of one RLE block: n copies of `byte` in 1 stored byte (n <= 128 KiB)."""
    out = struct.pack('<I', 0xFD2FB528) + bytes([0xA0]) + struct.pack('<I', n)
    blocks = b''
    left = n
    while left:
        m = min(left, 1 << 17); left -= m
        bh = (m << 3) | (1 << 1) | (1 if left == 0 else 0)
        blocks += struct.pack('<I', bh)[:3] + bytes([byte])
    return out + blocks

# 1. Aliased chunks: 4096 ST images of 512x512, every entry pointing at one RLE frame.
raw_len = 512 * 512 * 4
one = rle_frame(raw_len)
crc_raw = zlib.crc32(bytes(raw_len))
f = lfz([(UV, ST, (512, 512, 64, 64), 1, [(0, len(one), zlib.crc32(one), crc_raw)] * 4096)])
f += one
open('alias-bomb.lfz', 'wb').write(f)

# 2. A field claiming 24 GiB of samples (legal counts, 1 small chunk each: 6 slabs).
def claim(counts, slabs):
    ns, nt = counts[2], counts[3]
    frame = rle_frame(min(counts[0] * counts[1] * 4, 1 << 17))
    return lfz([(UV, ST, counts, 1, [(0, len(frame), zlib.crc32(frame), 0)] * (ns * nt))] * slabs) + frame
open('claims-24g.lfz', 'wb').write(claim((1024, 1024, 32, 32), 6))
open('claims-512g.lfz', 'wb').write(claim((4096, 4096, 64, 128), 1))

# 2b. 256 MiB of zeros in 256 distinct 43-byte chunks: no aliasing, a 6000:1 ratio.
raw_len = 512 * 512 * 4 * 4
frames = [rle_frame(raw_len) for _ in range(256)]
crc_raw = zlib.crc32(bytes(raw_len))
open('ratio-bomb.lfz', 'wb').write(lfz([(UV, ST, (1024, 1024, 16, 16), 1, [(fr, bytes(raw_len)) for fr in frames])]))

# 3. UV and ST planes coincide.
raw = bytes(4 * 4 * 4)
open('coincident-planes.lfz', 'wb').write(lfz([(UV, UV, (4, 4, 1, 1), 1, [(zstd_frame(raw), raw)])]))

# 4. Stored checksum right, contents undecodable (zstd frame cut short).
bad = zstd_frame(raw)[:-5]
open('undecodable.lfz', 'wb').write(lfz([(UV, ST, (4, 4, 1, 1), 1, [(bad, raw)])]))

# 5. Meshes.
open('huge-vertex.obj', 'w').write('v 0 0 0\nv 1 0 0\nv 3e38 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n')
open('nan-vertex.obj', 'w').write('v 0 0 0\nv 1 0 0\nv nan 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n')
open('no-uvs.obj', 'w').write('v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n')
pos = struct.pack('<9f', 0, 0, 0, 1, 0, 0, 0, 1, 0)
uvs = struct.pack('<6f', 0, 0, 1, 0, 0, 1)
def gltf(nodes, uri='tri.bin', idx_count=3, idx_len=6):
    return {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": nodes,
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2}]}],
            "buffers": [{"byteLength": 68, "uri": uri}],
            "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                            {"buffer": 0, "byteOffset": 36, "byteLength": 24},
                            {"buffer": 0, "byteOffset": 60, "byteLength": idx_len}],
            "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
                          {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"},
                          {"bufferView": 2, "componentType": 5123, "count": idx_count, "type": "SCALAR"}]}
open('tri.bin', 'wb').write(pos + uvs + struct.pack('<3H', 0, 1, 2) + b'\0\0')
json.dump(gltf([{"mesh": 0, "children": [1]}, {"children": [1]}]), open('node-cycle.gltf', 'w'))
json.dump(gltf([{"mesh": 0}], idx_count=1000000), open('accessor-lies.gltf', 'w'))
json.dump(gltf([{"mesh": 0}], uri='/etc/passwd'), open('uri-absolute.gltf', 'w'))
json.dump(gltf([{"mesh": 0}], uri='../hostile/tri.bin'), open('uri-parent.gltf', 'w'))

# 6. HCI parameters with a fractional camera count, and one with a NaN baseline.
hci = "num_cams_x = {x}\nnum_cams_y = 2\nbaseline_mm = {b}\nfocus_distance_m = 3.5\nfocal_length_mm = 100\nsensor_size_mm = 35\nimage_resolution_x_px = 4\nimage_resolution_y_px = 4\n"
import os
for name, x, b in [('hci-fractional', '1.5', '90'), ('hci-nan', '2', 'NaN')]:
    os.makedirs(name, exist_ok=True)
    open(f'{name}/parameters.cfg', 'w').write(hci.format(x=x, b=b))

# 7. A .lif whose header holds a 2 MiB token.
open('long-token.lif', 'wb').write(b'LIF1.0 ' + b'x' * (2 << 20) + b'\0')

# 8. A spline warp of 4000 control points (O(n^2) evaluation took minutes).
pts = ', '.join(f'{(i % 7) / 7:.3f}' for i in range(4000))
open('spline-4000.toml', 'w').write(f'[[warp]]\nkind = "spline"\npoints = [{pts}]\n')
# 9. A warp with an unknown key (its path was doubled: warp[0].points.points).
open('unknown-key.toml', 'w').write('[[warp]]\nkind = "repulse"\npoints = [1]\n')
