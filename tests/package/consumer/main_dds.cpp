// Links cas::dds (and through it Fast DDS): the domain a node would join.
#include <cas_dds/domain.hpp>
#include <cstdio>

int main() { std::printf("consumer_dds: domain %d\n", cas_dds::resolve_domain(std::nullopt)); }
