// The technique registry: one line per technique.
#include "illumination/technique.h"
#include "gpu/pipeline.h"
#include "sparse/errors.h"

namespace svi::illumination {

const std::vector<const Technique*>& techniques() {
    static const std::vector<const Technique*> table = {
        &eaTechnique(),
        &phongTechnique(),
        &laoTechnique(),
        &pwiTechnique(),
        &pathTechnique(),
        &shTechnique(),
    };
    return table;
}

std::vector<gpu::BindingSpec> Technique::extraBindings() const { return {}; }

std::vector<Light> Technique::defaultLights(const glm::dvec3& view) const {
    if (!usesLights()) return {};
    Light head;
    head.kind = Light::Kind::Directional;
    head.vector = view;
    return {head};
}

void checkLights(const Technique& technique, const std::vector<Light>& lights) {
    if (technique.takesAreaLights()) return;
    for (const Light& l : lights)
        if (l.spread > 0) {
            std::string takers;
            for (const Technique* t : techniques())
                if (t->takesAreaLights()) takers += (takers.empty() ? "" : ", ") + std::string(t->name());
            throw InputError("", "--light",
                             "'" + describe(l) + "': " + std::string(technique.name()) +
                                 " takes dir and point lights; cone and sphere lights are taken by " + takers);
        }
}

std::string techniqueNames() {
    std::string s;
    for (const Technique* t : techniques()) s += (s.empty() ? "" : ", ") + std::string(t->name());
    return s;
}

const Technique& findTechnique(std::string_view name, const std::string& field) {
    for (const Technique* t : techniques())
        if (t->name() == name) return *t;
    throw InputError("", field, "unknown technique '" + std::string(name) + "' (valid: " + techniqueNames() + ")");
}

}  // namespace svi::illumination
