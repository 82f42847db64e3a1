// Minimal PNG reading and writing with node:zlib: 8-bit greyscale/RGB/RGBA, non-interlaced (what
// shbake's png crate and Chromium's screenshots write). Returns/accepts { width, height, rgb }.
import { inflateSync, deflateSync } from 'node:zlib';

const SIGNATURE = Buffer.from([137, 80, 78, 71, 13, 10, 26, 10]);

/** Decodes a PNG to { width, height, rgb } (3 bytes per pixel; alpha is dropped). */
export function decodePng(buf) {
  if (!buf.subarray(0, 8).equals(SIGNATURE)) throw new Error('not a PNG');
  let pos = 8, width = 0, height = 0, depth = 0, colorType = 0, interlace = 0;
  const idat = [];
  while (pos + 8 <= buf.length) {
    const len = buf.readUInt32BE(pos);
    const type = buf.toString('latin1', pos + 4, pos + 8);
    const data = buf.subarray(pos + 8, pos + 8 + len);
    if (type === 'IHDR') {
      width = data.readUInt32BE(0);
      height = data.readUInt32BE(4);
      depth = data[8];
      colorType = data[9];
      interlace = data[12];
    } else if (type === 'IDAT') idat.push(data);
    else if (type === 'IEND') break;
    pos += 12 + len;
  }
  const channels = { 0: 1, 2: 3, 4: 2, 6: 4 }[colorType];
  if (depth !== 8 || !channels || interlace !== 0) {
    throw new Error(`unsupported PNG: depth ${depth}, colour type ${colorType}, interlace ${interlace}`);
  }
  const raw = inflateSync(Buffer.concat(idat));
  const stride = width * channels;
  const out = Buffer.alloc(width * height * channels);
  let prev = Buffer.alloc(stride);
  for (let y = 0; y < height; y++) {
    const filter = raw[y * (stride + 1)];
    const line = raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1));
    const cur = out.subarray(y * stride, (y + 1) * stride);
    for (let x = 0; x < stride; x++) {
      const a = x >= channels ? cur[x - channels] : 0;
      const b = prev[x];
      const c = x >= channels ? prev[x - channels] : 0;
      let v = line[x];
      if (filter === 1) v += a;
      else if (filter === 2) v += b;
      else if (filter === 3) v += (a + b) >> 1;
      else if (filter === 4) {
        const p = a + b - c, pa = Math.abs(p - a), pb = Math.abs(p - b), pc = Math.abs(p - c);
        v += pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
      } else if (filter !== 0) throw new Error(`bad PNG filter ${filter}`);
      cur[x] = v & 255;
    }
    prev = cur;
  }
  const rgb = Buffer.alloc(width * height * 3);
  for (let i = 0; i < width * height; i++) {
    for (let k = 0; k < 3; k++) rgb[3 * i + k] = out[i * channels + (channels < 3 ? 0 : k)];
  }
  return { width, height, rgb };
}

const CRC_TABLE = Array.from({ length: 256 }, (_, n) => {
  let c = n;
  for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
  return c >>> 0;
});
function crc32(buf) {
  let c = 0xffffffff;
  for (const b of buf) c = CRC_TABLE[(c ^ b) & 255] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}
function chunk(type, data) {
  const len = Buffer.alloc(4);
  len.writeUInt32BE(data.length);
  const td = Buffer.concat([Buffer.from(type, 'latin1'), data]);
  const crc = Buffer.alloc(4);
  crc.writeUInt32BE(crc32(td));
  return Buffer.concat([len, td, crc]);
}

/** Encodes { width, height, rgb } as an 8-bit RGB PNG. */
export function encodePng({ width, height, rgb }) {
  const ihdr = Buffer.alloc(13);
  ihdr.writeUInt32BE(width, 0);
  ihdr.writeUInt32BE(height, 4);
  ihdr[8] = 8;
  ihdr[9] = 2;
  const raw = Buffer.alloc((3 * width + 1) * height);
  for (let y = 0; y < height; y++) rgb.copy(raw, y * (3 * width + 1) + 1, y * 3 * width, (y + 1) * 3 * width);
  return Buffer.concat([SIGNATURE, chunk('IHDR', ihdr), chunk('IDAT', deflateSync(raw, { level: 9 })), chunk('IEND', Buffer.alloc(0))]);
}

/**
 * Compares two images over the object's pixels: mask = pixels where either image is not the
 * background (any channel > `threshold`). Returns { mean, max, maskPixels, over2 } with mean and max
 * the absolute channel difference as a fraction of 255 (maxBoth: over pixels both images cover), over2 the number of object pixels with a
 * channel differing by more than 2/255, over64 those differing by more than 64/255 (a quarter of
 * full scale: a shadow where the other image has light), and a diff image (|a − b| × 4).
 */
export function compareImages(a, b, threshold = 0) {
  if (a.width !== b.width || a.height !== b.height) throw new Error(`size ${a.width}x${a.height} vs ${b.width}x${b.height}`);
  let sum = 0, max = 0, mask = 0, over = 0, over64 = 0, maxBoth = 0;
  const diff = Buffer.alloc(a.rgb.length);
  for (let i = 0; i < a.width * a.height; i++) {
    let fg = false;
    let fa = false, fb = false;
    for (let k = 0; k < 3; k++) {
      if (a.rgb[3 * i + k] > threshold) fa = true;
      if (b.rgb[3 * i + k] > threshold) fb = true;
    }
    fg = fa || fb;
    if (!fg) continue;
    mask++;
    let worst = 0;
    for (let k = 0; k < 3; k++) {
      const d = Math.abs(a.rgb[3 * i + k] - b.rgb[3 * i + k]);
      sum += d;
      max = Math.max(max, d);
      worst = Math.max(worst, d);
      diff[3 * i + k] = Math.min(255, 4 * d);
    }
    if (worst > 2) over++;
    if (worst > 64) over64++;
    if (fa && fb) maxBoth = Math.max(maxBoth, worst);
  }
  return { mean: mask ? sum / (3 * mask) / 255 : 0, max: max / 255, maxBoth: maxBoth / 255, maskPixels: mask, over2: over, over64, diff: { width: a.width, height: a.height, rgb: diff } };
}
