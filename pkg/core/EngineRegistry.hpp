// Engine classes that checkpoints save and recreate, each registered by the file that defines
// it, with the list of its saved fields: the checkpoint looks a class up by its className()
// and needs to know none of them. An engine of a class not registered (PyRunner, whose Python
// side cannot be saved) is saved by name only.
#pragma once
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include "ArchiveIO.hpp"
#include "Engine.hpp"

namespace rockfill {

struct EngineClass {
    std::string name;
    std::function<bool(const Engine&)> is;                      // of this class (or derived from it)
    std::function<std::shared_ptr<Engine>()> make;              // a new one, default settings
    std::function<void(ByteWriter&, const Engine&)> write;      // its saved fields
    std::function<void(ByteReader&, Engine&)> read;
    std::function<void(Engine& to, const Engine& from)> assign; // settings and state, the object kept
};

void registerEngineClass(EngineClass c);                    // refuses a name registered twice
const EngineClass* findEngineClass(const std::string& name);  // null when not registered

// Registers E, default-constructible, whose saved fields are listed by fields(io, e): one list
// for the writer (const E) and the reader (E), in the order of the file.
template <class E>
struct EngineRegistration {
    template <class Fields>
    explicit EngineRegistration(Fields fields) {
        EngineClass c;
        c.name = E().className();
        c.is = [](const Engine& e) { return dynamic_cast<const E*>(&e) != nullptr; };
        c.make = [] { return std::shared_ptr<Engine>(std::make_shared<E>()); };
        c.write = [fields](ByteWriter& w, const Engine& e) { fields(w, static_cast<const E&>(e)); };
        c.read = [fields](ByteReader& r, Engine& e) { fields(r, static_cast<E&>(e)); };
        c.assign = [](Engine& to, const Engine& from) { static_cast<E&>(to) = static_cast<const E&>(from); };
        registerEngineClass(std::move(c));
    }
};

}  // namespace rockfill
