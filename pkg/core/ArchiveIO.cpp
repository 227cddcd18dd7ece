#include "ArchiveIO.hpp"
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <algorithm>
#include <cerrno>
#include <fstream>
#include <cstdio>
#include <sstream>
#include "Error.hpp"

namespace rockfill {

std::uint64_t fnv1a64(const char* data, std::size_t n) {
    std::uint64_t h = 0xcbf29ce484222325ull;
    for (std::size_t i = 0; i < n; ++i) {
        h ^= std::uint8_t(data[i]);
        h *= 0x100000001b3ull;
    }
    return h;
}

namespace {
constexpr std::uint32_t kByteOrderMark = 0x01020304u;
constexpr std::size_t kHeaderSize = 8 + 4 + 4 + 4 + 8 + 8;

struct Header {
    char magic[8];
    std::uint32_t version, byteOrder;
    std::uint8_t sizes[4];
    std::uint64_t payloadSize, checksum;
};

std::string hex(std::uint64_t v) {
    std::ostringstream o;
    o << "0x" << std::hex << v;
    return o.str();
}

// A damaged file's bytes shown in a message: printable ASCII as it is, anything else as \xNN, so
// the message stays valid text (and a zero byte does not cut it short).
std::string printable(const std::string& raw) {
    std::string out;
    for (unsigned char c : raw) {
        if (c >= 0x20 && c < 0x7f && c != '\\') {
            out += char(c);
        } else {
            char code[5];
            std::snprintf(code, sizeof code, "\\x%02x", unsigned(c));
            out += code;
        }
    }
    return out;
}
}  // namespace

std::string frameArchive(const ArchiveKind& kind, const std::string& payload) {
    ByteWriter w;
    for (char c : kind.magic) w.pod(c);
    w.pod(kind.version);
    w.pod(kByteOrderMark);
    for (std::uint8_t s : {std::uint8_t(sizeof(int)), std::uint8_t(sizeof(long)), std::uint8_t(sizeof(double)), std::uint8_t(0)})
        w.pod(s);
    w.pod(std::uint64_t(payload.size()));
    w.pod(fnv1a64(payload.data(), payload.size()));
    return w.data() + payload;
}

std::string unframeArchive(const ArchiveKind& kind, const std::string& file, const std::string& source) {
    const std::string what = std::string(kind.what) + " " + source + ": ";
    if (file.size() < kHeaderSize)
        throw InputError(what + "truncated: " + str(file.size()) + " bytes, less than the " + str(kHeaderSize) +
                         "-byte header");
    Header h;
    ByteReader r(file, source);
    for (char& c : h.magic) r.pod(c);
    r.pod(h.version);
    r.pod(h.byteOrder);
    for (std::uint8_t& s : h.sizes) r.pod(s);
    r.pod(h.payloadSize);
    r.pod(h.checksum);
    if (std::memcmp(h.magic, kind.magic, 8) != 0) throw InputError(what + "not a rockfill " + kind.what + " (wrong magic bytes)");
    if (h.byteOrder != kByteOrderMark)
        throw InputError(what + "written on a machine of the other byte order (byte-order mark " + hex(h.byteOrder) +
                         "); it can only be read there");
    if (h.version != kind.version)
        throw InputError(what + "format version " + str(h.version) + "; this build reads version " + str(kind.version) +
                         " only (restart the run, or resume it with the build that wrote the file)");
    if (h.sizes[0] != sizeof(int) || h.sizes[1] != sizeof(long) || h.sizes[2] != sizeof(double))
        throw InputError(what + "written with sizes int/long/double = " + str(int(h.sizes[0])) + "/" + str(int(h.sizes[1])) +
                         "/" + str(int(h.sizes[2])) + " bytes; this build has " + str(sizeof(int)) + "/" +
                         str(sizeof(long)) + "/" + str(sizeof(double)));
    const std::size_t have = file.size() - kHeaderSize;
    if (have < h.payloadSize)
        throw InputError(what + "truncated: the header announces a payload of " + str(h.payloadSize) + " bytes, the file has " +
                         str(have));
    if (have > h.payloadSize)
        throw InputError(what + str(have - h.payloadSize) + " bytes after the announced payload of " + str(h.payloadSize) +
                         " (corrupted, or two files joined)");
    const std::uint64_t sum = fnv1a64(file.data() + kHeaderSize, have);
    if (sum != h.checksum)
        throw InputError(what + "checksum mismatch (stored " + hex(h.checksum) + ", computed " + hex(sum) +
                         "): the file is corrupted");
    return file.substr(kHeaderSize);
}

void writeFileAtomically(const std::string& path, const std::string& data) {
    const std::size_t slash = path.find_last_of('/');
    const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
    const std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
    std::string tmp = dir + "/." + base + ".tmp-XXXXXX";
    const int fd = mkstemp(tmp.data());
    if (fd < 0) throw InputError(path + ": cannot create a temporary file in " + dir + ": " + std::strerror(errno));
    auto fail = [&](const char* step) {
        const std::string why = std::strerror(errno);
        ::close(fd);
        ::unlink(tmp.c_str());
        throw InputError(path + ": " + step + " failed: " + why + " (the previous file, if any, is unchanged)");
    };
    for (std::size_t done = 0; done < data.size();) {
        const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) fail("writing");
        done += std::size_t(n);
    }
    if (::fchmod(fd, 0644) != 0) fail("chmod");
    if (::fsync(fd) != 0) fail("fsync");
    if (::close(fd) != 0) {
        const std::string why = std::strerror(errno);
        ::unlink(tmp.c_str());
        throw InputError(path + ": closing failed: " + why);
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
        const std::string why = std::strerror(errno);
        ::unlink(tmp.c_str());
        throw InputError(path + ": rename from " + tmp + " failed: " + why);
    }
    // The rename itself is durable only once the folder is synced.
    const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
    if (dfd >= 0) {
        ::fsync(dfd);
        ::close(dfd);
    }
}

std::string readWholeFile(const std::string& path, const char* what) {
    std::ifstream in(path, std::ios::binary);
    if (!in) {
        const int err = errno;
        throw InputError(std::string(what) + " " + path + ": " + (err == ENOENT ? "no such file" : std::strerror(err)));
    }
    std::ostringstream o;
    o << in.rdbuf();
    if (in.bad()) throw InputError(std::string(what) + " " + path + ": read error");
    return o.str();
}

// ---------------------------------------------------------------- reader
void ByteReader::fail(const std::string& what) const {
    throw InputError(source_ + ": " + what + " (section '" + section_ + "', byte " + str(pos_) + " of " + str(data_.size()) +
                     ")");
}

void ByteReader::need(std::size_t n) const {
    if (n > data_.size() - pos_) fail("truncated: " + str(n) + " more bytes needed, " + str(data_.size() - pos_) + " left");
}

std::size_t ByteReader::count(std::size_t minBytesPerItem) {
    std::uint64_t n = 0;
    pod(n);
    // A count larger than what is left is a damaged file, not a reason to allocate terabytes.
    if (n > (data_.size() - pos_) / std::max<std::size_t>(minBytesPerItem, 1))
        fail("a count of " + str(n) + " items does not fit in the " + str(data_.size() - pos_) + " bytes left");
    return std::size_t(n);
}

void ByteReader::section(const char* name) {
    std::string tag;
    bytes(tag);
    if (tag != name) fail("expected section '" + std::string(name) + "', found '" + printable(tag.substr(0, 40)) + "'");
    section_ = name;
}

void ByteReader::expectEnd() {
    if (pos_ != data_.size()) fail(str(data_.size() - pos_) + " unread bytes at the end");
}

}  // namespace rockfill
