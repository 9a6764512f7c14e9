#include "common/map/tile_codec.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include <zstd.h>
#include <zstd_errors.h>

#include "absl/strings/str_cat.h"

namespace lessmap {
namespace {

// Format 1 wrote each line's fields together; format 2 writes each field as one column over
// all lines, which zstd compresses ~12 % better (like values sit together). Both decode.
constexpr char kMagic[3] = {'L', 'M', 'T'};
constexpr char kFormatRows = 1;
constexpr char kFormatColumns = 2;
// Per line: dx0, dy0, dx1, dy1, flags, log-odds, observations, id delta, version deltas.
constexpr int kFieldsPerLine = 10;
// Fields stored unsigned (the others are zig-zag signed).
constexpr bool kUnsignedField[kFieldsPerLine] = {false, false, false, false, true,
                                                 false, true,  false, false, false};
constexpr int kZstdLevel = 19;  // tiles are written rarely and read often
constexpr int64_t kMaxCoordMm = int64_t{1} << 40;  // ~1e9 m: far beyond any site

uint64_t ZigZag(int64_t v) { return (static_cast<uint64_t>(v) << 1) ^ static_cast<uint64_t>(v >> 63); }
int64_t UnZigZag(uint64_t v) { return static_cast<int64_t>(v >> 1) ^ -static_cast<int64_t>(v & 1); }

void PutVarint(std::string* out, uint64_t v) {
  while (v >= 0x80) {
    out->push_back(static_cast<char>((v & 0x7f) | 0x80));
    v >>= 7;
  }
  out->push_back(static_cast<char>(v));
}
void PutSigned(std::string* out, int64_t v) { PutVarint(out, ZigZag(v)); }

int64_t Quantize(double v, double quantum) {
  if (!std::isfinite(v)) return 0;
  const double q = std::round(v / quantum);
  return static_cast<int64_t>(std::clamp(q, -static_cast<double>(kMaxCoordMm),
                                         static_cast<double>(kMaxCoordMm)));
}

struct QLine {
  int64_t x0, y0, x1, y1;  // mm relative to the tile origin
  const MapLine* line;
};

class Reader {
 public:
  explicit Reader(std::string_view data) : data_(data) {}
  bool Varint(uint64_t* v) {
    uint64_t result = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (pos_ >= data_.size()) return false;
      const uint8_t b = static_cast<uint8_t>(data_[pos_++]);
      if (shift == 63 && b > 1) return false;  // overflow
      result |= static_cast<uint64_t>(b & 0x7f) << shift;
      if (!(b & 0x80)) {
        *v = result;
        return true;
      }
    }
    return false;
  }
  bool Signed(int64_t* v) {
    uint64_t u;
    if (!Varint(&u)) return false;
    *v = UnZigZag(u);
    return true;
  }
  bool Bytes(size_t n, std::string_view* out) {
    if (n > data_.size() - pos_) return false;
    *out = data_.substr(pos_, n);
    pos_ += n;
    return true;
  }
  size_t remaining() const { return data_.size() - pos_; }

 private:
  std::string_view data_;
  size_t pos_ = 0;
};

absl::Status Corrupt(const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat("tile codec: corrupt or truncated ", what));
}

Eigen::Vector2d NormalFromSide(const Eigen::Vector2d& p0, const Eigen::Vector2d& p1, bool left) {
  const Eigen::Vector2d d = p1 - p0;
  const double n = d.norm();
  if (n <= 0.0) return Eigen::Vector2d::UnitY();
  const Eigen::Vector2d left_normal(-d.y() / n, d.x() / n);
  return left ? left_normal : Eigen::Vector2d(-left_normal);
}

bool NormalIsLeft(const MapLine& l) {
  const Eigen::Vector2d d = l.p1 - l.p0;
  return l.normal.x() * -d.y() + l.normal.y() * d.x() >= 0.0;
}

}  // namespace

MapLine QuantizeLine(const MapLine& line, const Eigen::Vector2d& origin) {
  MapLine q = line;
  const bool left = NormalIsLeft(line);
  for (int i = 0; i < 2; ++i) {
    q.p0[i] = origin[i] + Quantize(line.p0[i] - origin[i], kTileCoordQuantumM) * kTileCoordQuantumM;
    q.p1[i] = origin[i] + Quantize(line.p1[i] - origin[i], kTileCoordQuantumM) * kTileCoordQuantumM;
  }
  q.normal = NormalFromSide(q.p0, q.p1, left);
  q.log_odds = Quantize(line.log_odds, kTileLogOddsQuantum) * kTileLogOddsQuantum;
  return q;
}

std::string EncodeTile(const Tile& tile) {
  const Eigen::Vector2d origin = tile.Origin();
  std::vector<QLine> q;
  q.reserve(tile.lines.size());
  for (const MapLine& l : tile.lines) {
    q.push_back({Quantize(l.p0.x() - origin.x(), kTileCoordQuantumM),
                 Quantize(l.p0.y() - origin.y(), kTileCoordQuantumM),
                 Quantize(l.p1.x() - origin.x(), kTileCoordQuantumM),
                 Quantize(l.p1.y() - origin.y(), kTileCoordQuantumM), &l});
  }
  // Canonical order: by p0 (x then y), then id, so equal maps give equal bytes.
  std::sort(q.begin(), q.end(), [](const QLine& a, const QLine& b) {
    return std::tie(a.x0, a.y0, a.line->id) < std::tie(b.x0, b.y0, b.line->id);
  });

  std::string raw(kMagic, sizeof(kMagic));
  raw.push_back(kFormatColumns);
  PutVarint(&raw, tile.key.site.size());
  raw += tile.key.site;
  PutSigned(&raw, tile.key.level);
  PutSigned(&raw, tile.key.ix);
  PutSigned(&raw, tile.key.iy);
  PutVarint(&raw, static_cast<uint64_t>(std::max<int64_t>(1, Quantize(tile.size_m, kTileCoordQuantumM))));
  PutSigned(&raw, tile.version);
  PutVarint(&raw, q.size());
  std::string columns[kFieldsPerLine];
  int64_t px = 0, py = 0;
  uint64_t pid = 0;
  for (const QLine& ql : q) {
    const MapLine& l = *ql.line;
    const uint64_t flags = (static_cast<uint64_t>(l.label) << 2) | (l.tentative ? 2u : 0u) |
                           (NormalIsLeft(l) ? 1u : 0u);
    const int64_t fields[kFieldsPerLine] = {ql.x0 - px,
                                            ql.y0 - py,
                                            ql.x1 - ql.x0,
                                            ql.y1 - ql.y0,
                                            static_cast<int64_t>(flags),
                                            Quantize(l.log_odds, kTileLogOddsQuantum),
                                            std::max(0, l.observations),
                                            static_cast<int64_t>(l.id - pid),
                                            tile.version - l.last_version,
                                            l.last_version - l.first_version};
    for (int f = 0; f < kFieldsPerLine; ++f) {
      if (kUnsignedField[f]) {
        PutVarint(&columns[f], static_cast<uint64_t>(fields[f]));
      } else {
        PutSigned(&columns[f], fields[f]);
      }
    }
    px = ql.x0;
    py = ql.y0;
    pid = l.id;
  }
  for (const std::string& column : columns) raw += column;

  std::string out(ZSTD_compressBound(raw.size()), '\0');
  ZSTD_CCtx* cctx = ZSTD_createCCtx();
  ZSTD_CCtx_setParameter(cctx, ZSTD_c_compressionLevel, kZstdLevel);
  ZSTD_CCtx_setParameter(cctx, ZSTD_c_checksumFlag, 1);
  const size_t n = ZSTD_compress2(cctx, out.data(), out.size(), raw.data(), raw.size());
  ZSTD_freeCCtx(cctx);
  out.resize(ZSTD_isError(n) ? 0 : n);
  return out;
}

absl::StatusOr<Tile> DecodeTile(std::string_view bytes) {
  const unsigned long long content = ZSTD_getFrameContentSize(bytes.data(), bytes.size());
  if (content == ZSTD_CONTENTSIZE_ERROR || content == ZSTD_CONTENTSIZE_UNKNOWN) {
    return Corrupt("zstd frame header");
  }
  if (content > kMaxDecodedTileBytes) return Corrupt("tile (too large)");
  std::string raw(static_cast<size_t>(content), '\0');
  const size_t n = ZSTD_decompress(raw.data(), raw.size(), bytes.data(), bytes.size());
  if (ZSTD_isError(n)) {
    if (ZSTD_getErrorCode(n) == ZSTD_error_checksum_wrong) {
      return absl::DataLossError("tile codec: checksum mismatch");
    }
    return Corrupt(absl::StrCat("zstd frame (", ZSTD_getErrorName(n), ")"));
  }
  if (n != raw.size()) return Corrupt("zstd frame size");

  Reader r(raw);
  std::string_view magic, format;
  if (!r.Bytes(sizeof(kMagic), &magic) || std::memcmp(magic.data(), kMagic, sizeof(kMagic)) != 0 ||
      !r.Bytes(1, &format) || (format[0] != kFormatRows && format[0] != kFormatColumns)) {
    return Corrupt("magic/format");
  }
  Tile tile;
  uint64_t site_len, size_mm, count;
  int64_t level, ix, iy;
  std::string_view site;
  if (!r.Varint(&site_len) || site_len > 1024 || !r.Bytes(site_len, &site)) return Corrupt("site");
  tile.key.site = std::string(site);
  if (!r.Signed(&level) || !r.Signed(&ix) || !r.Signed(&iy)) return Corrupt("key");
  constexpr int64_t kI32Max = std::numeric_limits<int32_t>::max();
  constexpr int64_t kI32Min = std::numeric_limits<int32_t>::min();
  for (int64_t v : {level, ix, iy}) {
    if (v < kI32Min || v > kI32Max) return Corrupt("key (out of range)");
  }
  tile.key.level = static_cast<int32_t>(level);
  tile.key.ix = static_cast<int32_t>(ix);
  tile.key.iy = static_cast<int32_t>(iy);
  if (!r.Varint(&size_mm) || size_mm == 0 || size_mm > 1'000'000'000) return Corrupt("tile size");
  tile.size_m = static_cast<double>(size_mm) * kTileCoordQuantumM;
  if (!r.Signed(&tile.version)) return Corrupt("version");
  // Every line takes at least one byte per field, which bounds the count before allocating.
  if (!r.Varint(&count) || count > kMaxLinesPerTile || count > r.remaining() / kFieldsPerLine) {
    return Corrupt("line count");
  }
  // fields[i * kFieldsPerLine + f], read line by line (format 1) or column by column (2).
  std::vector<int64_t> fields(count * kFieldsPerLine);
  const bool by_rows = format[0] == kFormatRows;
  const uint64_t outer = by_rows ? count : kFieldsPerLine;
  const uint64_t inner = by_rows ? kFieldsPerLine : count;
  for (uint64_t a = 0; a < outer; ++a) {
    for (uint64_t b = 0; b < inner; ++b) {
      const uint64_t i = by_rows ? a : b;
      const int f = static_cast<int>(by_rows ? b : a);
      int64_t* v = &fields[i * kFieldsPerLine + f];
      uint64_t u = 0;
      if (kUnsignedField[f]) {
        if (!r.Varint(&u) || u > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
          return Corrupt(absl::StrCat("line ", i));
        }
        *v = static_cast<int64_t>(u);
      } else if (!r.Signed(v)) {
        return Corrupt(absl::StrCat("line ", i));
      }
    }
  }
  const Eigen::Vector2d origin = tile.Origin();
  tile.lines.reserve(count);
  int64_t px = 0, py = 0;
  uint64_t pid = 0;
  for (uint64_t i = 0; i < count; ++i) {
    const int64_t* fl = &fields[i * kFieldsPerLine];
    const int64_t dx0 = fl[0], dy0 = fl[1], dx1 = fl[2], dy1 = fl[3], lo = fl[5], did = fl[7],
                  dv = fl[8], dfv = fl[9];
    const uint64_t flags = static_cast<uint64_t>(fl[4]), obs = static_cast<uint64_t>(fl[6]);
    for (int64_t v : {dx0, dy0, dx1, dy1}) {
      if (v < -kMaxCoordMm || v > kMaxCoordMm) return Corrupt(absl::StrCat("line ", i, " coordinates"));
    }
    const int64_t x0 = px + dx0, y0 = py + dy0;
    if (std::abs(x0) > kMaxCoordMm || std::abs(y0) > kMaxCoordMm) {
      return Corrupt(absl::StrCat("line ", i, " coordinates"));
    }
    const uint64_t label = flags >> 2;
    if (label < static_cast<uint64_t>(Label::kWhitePaint) ||
        label > static_cast<uint64_t>(Label::kYellowPaint)) {
      return Corrupt(absl::StrCat("line ", i, " label"));
    }
    if (obs > static_cast<uint64_t>(std::numeric_limits<int32_t>::max()) ||
        std::abs(lo) > (int64_t{1} << 40) || dv < 0 || dfv < 0 || dv > (int64_t{1} << 60) ||
        dfv > (int64_t{1} << 60)) {
      return Corrupt(absl::StrCat("line ", i, " attributes"));
    }
    MapLine l;
    l.p0 = origin + Eigen::Vector2d(x0, y0) * kTileCoordQuantumM;
    l.p1 = origin + Eigen::Vector2d(x0 + dx1, y0 + dy1) * kTileCoordQuantumM;
    l.normal = NormalFromSide(l.p0, l.p1, flags & 1u);
    l.label = static_cast<Label>(label);
    l.tentative = (flags & 2u) != 0;
    l.log_odds = lo * kTileLogOddsQuantum;
    l.observations = static_cast<int32_t>(obs);
    l.id = pid + static_cast<uint64_t>(did);
    l.last_version = tile.version - dv;
    l.first_version = l.last_version - dfv;
    pid = l.id;
    px = x0;
    py = y0;
    tile.lines.push_back(l);
  }
  if (r.remaining() != 0) return Corrupt("tile (trailing bytes)");
  return tile;
}

}  // namespace lessmap
