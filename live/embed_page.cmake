# cmake -DIN=page.html -DOUT=page.cpp -P embed_page.cmake: the page as a C++
# string (cas::live::page()), so that the programs serve it with no file to find.
file(READ "${IN}" content)
string(FIND "${content}" ")CASPAGE\"" clash)
if(NOT clash EQUAL -1)
  message(FATAL_ERROR "${IN} holds the raw string's delimiter )CASPAGE\"")
endif()
file(WRITE "${OUT}.tmp" "// Generated from live/page.html by live/embed_page.cmake: do not edit.\n#include <string>\nnamespace cas::live {\nconst std::string& page() {\n  static const std::string text = R\"CASPAGE(${content})CASPAGE\";\n  return text;\n}\n}  // namespace cas::live\n")
file(COPY_FILE "${OUT}.tmp" "${OUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUT}.tmp")
