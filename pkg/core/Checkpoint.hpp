// Checkpoints: the whole state a run needs to continue bit-identically, in a versioned,
// checksummed binary file (ArchiveIO.hpp), with an opaque block of application data (the
// oedometer runner keeps its own state there). What is saved and why: docs/checkpoint.md.
#pragma once
#include <cstdint>
#include <string>

namespace rockfill {

class Scene;

// On restore, the engine list is either matched against the scene's own (same classes in the
// same order; their settings and state are overwritten, the objects kept, so references held by
// a caller stay valid) or recreated from the file (engines of classes not registered in
// EngineRegistry.hpp, such as PyRunner, cannot be: their Python side is not in the file).
enum class EngineRestore { MatchExisting, Recreate };

struct Checkpoint {
    static constexpr std::uint32_t formatVersion = 4;  // 2: density scaling; 3: contact un0; 4: servo stepGain (docs/checkpoint.md)

    static std::string bytes(const Scene& s, const std::string& appData = "");
    // Atomic: an interrupted save leaves the previous file under `path`.
    static void save(const Scene& s, const std::string& path, const std::string& appData = "");
    // All or nothing: on any defect (another version, truncated, corrupted, an engine list that
    // does not match) InputError naming `path` and the defect, and `s` is unchanged. Returns
    // the application data.
    static std::string restore(Scene& s, const std::string& path, EngineRestore engines);
    static std::string restoreBytes(Scene& s, const std::string& file, const std::string& source, EngineRestore engines);

private:
    template <class Io, class SceneT>
    static void sceneFields(Io& io, SceneT& s);
    static void rebuildIndices(Scene& s);
};

}  // namespace rockfill
