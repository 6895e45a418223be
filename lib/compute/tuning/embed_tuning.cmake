# Writes OUT: a C++ file defining silk::kShippedTuningText, the text of the tuning file IN
# (lib/compute/tuning/pocl-x86_64.json), so the library needs no data file at run time.
file(READ ${IN} text)
get_filename_component(name ${IN} NAME)
string(LENGTH "${text}" len)
set(chunks "")
set(pos 0)
while(pos LESS len)
  string(SUBSTRING "${text}" ${pos} 4000 piece)
  string(APPEND chunks "R\"silk_json(${piece})silk_json\"\n")
  math(EXPR pos "${pos} + 4000")
endwhile()
file(WRITE ${OUT}.new "namespace silk {\nextern const char kShippedTuningName[] = \"${name}\";\nextern const char kShippedTuningText[] =\n${chunks};\n}  // namespace silk\n")
execute_process(COMMAND ${CMAKE_COMMAND} -E copy_if_different ${OUT}.new ${OUT})
