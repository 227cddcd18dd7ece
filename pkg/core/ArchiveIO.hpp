// Binary state files: byte writer and reader, the versioned, checksummed container around a
// payload, and the atomic file write. Kept apart from the physics: only checkpoints use it.
//
// Container: magic (8 bytes) | format version (u32) | byte-order mark (u32) | sizes of int, long,
// double (3 x u8, 1 spare) | payload size (u64) | FNV-1a 64 of the payload (u64) | payload.
// Values are in the writer's byte order; a reader of the other order refuses the file.
#pragma once
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>
#include "Math.hpp"

namespace rockfill {

std::uint64_t fnv1a64(const char* data, std::size_t n);

// What a container holds: its magic bytes, the version this build reads and writes, and a name
// for messages ("checkpoint").
struct ArchiveKind {
    char magic[8];
    std::uint32_t version;
    const char* what;
};

std::string frameArchive(const ArchiveKind& kind, const std::string& payload);
// The payload of a container, after checking magic, version, byte order, sizes, length and
// checksum; InputError naming `source` and the defect otherwise.
std::string unframeArchive(const ArchiveKind& kind, const std::string& file, const std::string& source);

// Temporary file in the same folder, fsync, rename over `path`, fsync of the folder: a reader
// sees the old file or the new one, never a part of either.
void writeFileAtomically(const std::string& path, const std::string& data);
std::string readWholeFile(const std::string& path, const char* what);

// One field list per record type serves the writer (const record) and the reader:
//   template <class Io, class K> IfRecord<K, Wall> fields(Io& io, K& w) { io.pods(w.point, ...); }
template <class K, class T>
using IfRecord = std::enable_if_t<std::is_same_v<std::remove_const_t<K>, T>>;

template <class T>
constexpr bool isPlainValue = std::is_arithmetic_v<T> || std::is_enum_v<T>;

class ByteWriter {
public:
    template <class T>
    std::enable_if_t<isPlainValue<T>> pod(const T& v) {
        const char* p = reinterpret_cast<const char*>(&v);
        out_.append(p, sizeof(T));
    }
    void pod(const bool& v) { pod(std::uint8_t(v)); }
    void pod(const Vec2& v) { pod(v.x); pod(v.y); }
    template <class... T>
    void pods(const T&... v) {
        (pod(v), ...);
    }
    template <class T>
    std::enable_if_t<isPlainValue<T>> array(const std::vector<T>& v) {
        pod(std::uint64_t(v.size()));
        out_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
    }
    void array(const std::vector<Vec2>& v) {
        pod(std::uint64_t(v.size()));
        for (const Vec2& x : v) pod(x);
    }
    void bytes(const std::string& s) {
        pod(std::uint64_t(s.size()));
        out_.append(s);
    }
    // Records of a struct type, each written by fields(writer, record).
    template <class T, class Fields>
    void records(const std::vector<T>& v, Fields fields) {
        pod(std::uint64_t(v.size()));
        for (const T& k : v) fields(*this, k);
    }
    // A named tag, so that a reader out of step says where.
    void section(const char* name) { bytes(name); }
    const std::string& data() const { return out_; }

private:
    std::string out_;
};

class ByteReader {
public:
    ByteReader(const std::string& data, std::string source) : data_(data), source_(std::move(source)) {}
    template <class T>
    std::enable_if_t<isPlainValue<T>> pod(T& v) {
        need(sizeof(T));
        std::memcpy(&v, data_.data() + pos_, sizeof(T));
        pos_ += sizeof(T);
    }
    void pod(bool& v) {
        std::uint8_t b = 0;
        pod(b);
        v = b != 0;
    }
    void pod(Vec2& v) { pod(v.x); pod(v.y); }
    template <class... T>
    void pods(T&... v) {
        (pod(v), ...);
    }
    template <class T>
    std::enable_if_t<isPlainValue<T>> array(std::vector<T>& v) {
        const std::size_t n = count(sizeof(T));
        v.resize(n);
        need(n * sizeof(T));
        std::memcpy(v.data(), data_.data() + pos_, n * sizeof(T));
        pos_ += n * sizeof(T);
    }
    void array(std::vector<Vec2>& v) {
        v.resize(count(2 * sizeof(double)));
        for (Vec2& x : v) pod(x);
    }
    void bytes(std::string& s) {
        const std::size_t n = count(1);
        need(n);
        s.assign(data_.data() + pos_, n);
        pos_ += n;
    }
    template <class T, class Fields>
    void records(std::vector<T>& v, Fields fields) {
        v.resize(count(1));
        for (T& k : v) fields(*this, k);
    }
    void section(const char* name);
    void expectEnd();
    [[noreturn]] void fail(const std::string& what) const;
    const std::string& source() const { return source_; }

private:
    void need(std::size_t n) const;
    std::size_t count(std::size_t minBytesPerItem);
    const std::string& data_;
    std::string source_, section_ = "start";
    std::size_t pos_ = 0;
};

}  // namespace rockfill
