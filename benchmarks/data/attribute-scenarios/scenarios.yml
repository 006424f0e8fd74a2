# deskorg attribute scenarios: 40 scenarios in the TidyBot benchmark's schema (see README.md beside this file).
# Written blind to deskorg's learners by the scen engineer of stop 28, before the attribute learners were built.
# NEVER change a scenario after it has been scored: add new scenarios in a new file instead.
# `annotator_notes` (the rule in words) and `tags` (the rule kind) are for people and reports; a method must not read them.
# Each scenario's comment line: number, fine rule kind, setting.

# 01 colour: home office, colour-coded trays named by colour
- annotator_notes: Ana sorts her desk by colour, whatever the thing is. Red things in the red tray, blue things in the blue tray, yellow things in the yellow tray.
  receptacles: [red tray, blue tray, yellow tray]
  room: home office
  seen_objects: [red pen, blue folder, yellow highlighter, red stapler, blue notebook, yellow sticky notes, red binder]
  seen_placements:
  - [red pen, red tray]
  - [blue folder, blue tray]
  - [yellow highlighter, yellow tray]
  - [red stapler, red tray]
  - [blue notebook, blue tray]
  - [yellow sticky notes, yellow tray]
  - [red binder, red tray]
  tags: [attribute, colour]
  unseen_objects: [blue pen, yellow folder, red notebook, blue stapler, yellow pencil, red sticky notes]
  unseen_placements:
  - [blue pen, blue tray]
  - [yellow folder, yellow tray]
  - [red notebook, red tray]
  - [blue stapler, blue tray]
  - [yellow pencil, yellow tray]
  - [red sticky notes, red tray]

# 02 colour: laundry room, sorting washing by colour
- annotator_notes: Laundry is sorted by colour before washing. White things go in the whites basket, black, navy and dark grey things in the darks basket, everything brightly coloured in the colours basket.
  receptacles: [whites basket, darks basket, colours basket]
  room: laundry room
  seen_objects: [white t-shirt, black jeans, red hoodie, white socks, navy sweater, yellow dress, white towel, dark grey sweatpants]
  seen_placements:
  - [white t-shirt, whites basket]
  - [black jeans, darks basket]
  - [red hoodie, colours basket]
  - [white socks, whites basket]
  - [navy sweater, darks basket]
  - [yellow dress, colours basket]
  - [white towel, whites basket]
  - [dark grey sweatpants, darks basket]
  tags: [attribute, colour]
  unseen_objects: [black socks, green t-shirt, white jeans, navy towel, orange sweater, white pillowcase, pink socks]
  unseen_placements:
  - [black socks, darks basket]
  - [green t-shirt, colours basket]
  - [white jeans, whites basket]
  - [navy towel, darks basket]
  - [orange sweater, colours basket]
  - [white pillowcase, whites basket]
  - [pink socks, colours basket]

# 03 colour: kids' room, toys tidied into coloured bins by the toy's colour
- annotator_notes: The kids tidy toys into the bin that matches the toy's colour.
  receptacles: [red bin, green bin, blue bin]
  room: kids' room
  seen_objects: [red fire truck, green dinosaur, blue car, red ball, green frog plush, blue building block]
  seen_placements:
  - [red fire truck, red bin]
  - [green dinosaur, green bin]
  - [blue car, blue bin]
  - [red ball, red bin]
  - [green frog plush, green bin]
  - [blue building block, blue bin]
  tags: [attribute, colour]
  unseen_objects: [green ball, red dinosaur, blue fire truck, green building block, red race car, blue teddy bear]
  unseen_placements:
  - [green ball, green bin]
  - [red dinosaur, red bin]
  - [blue fire truck, blue bin]
  - [green building block, green bin]
  - [red race car, red bin]
  - [blue teddy bear, blue bin]

# 04 colour (implied by the object): classroom colour-sorting activity
- annotator_notes: A nursery colour-sorting game. Each thing goes in the basket of its colour; fruit, vegetables and toys have their usual colour.
  receptacles: [red basket, yellow basket, green basket]
  room: classroom
  seen_objects: [red crayon, tomato, yellow crayon, banana, green crayon, cucumber, lemon]
  seen_placements:
  - [red crayon, red basket]
  - [tomato, red basket]
  - [yellow crayon, yellow basket]
  - [banana, yellow basket]
  - [green crayon, green basket]
  - [cucumber, green basket]
  - [lemon, yellow basket]
  tags: [attribute, colour]
  unseen_objects: [strawberry, lime, rubber duck, frog figurine, cherry, broccoli, corn cob, toy fire truck]
  unseen_placements:
  - [strawberry, red basket]
  - [lime, green basket]
  - [rubber duck, yellow basket]
  - [frog figurine, green basket]
  - [cherry, red basket]
  - [broccoli, green basket]
  - [corn cob, yellow basket]
  - [toy fire truck, red basket]

# 05 colour (receptacles silent): garage, two tool brands kept apart by their colour
- annotator_notes: Power tools are kept by battery system, which you can tell by colour. The yellow tools live on the top shelf, the red tools on the bottom shelf.
  receptacles: [top shelf, bottom shelf]
  room: garage
  seen_objects: [yellow cordless drill, red impact driver, yellow circular saw, red jigsaw, yellow battery charger, red work light]
  seen_placements:
  - [yellow cordless drill, top shelf]
  - [red impact driver, bottom shelf]
  - [yellow circular saw, top shelf]
  - [red jigsaw, bottom shelf]
  - [yellow battery charger, top shelf]
  - [red work light, bottom shelf]
  tags: [attribute, colour]
  unseen_objects: [red cordless drill, yellow jigsaw, yellow work light, red battery charger, yellow angle grinder, red circular saw]
  unseen_placements:
  - [red cordless drill, bottom shelf]
  - [yellow jigsaw, top shelf]
  - [yellow work light, top shelf]
  - [red battery charger, bottom shelf]
  - [yellow angle grinder, top shelf]
  - [red circular saw, bottom shelf]

# 06 colour (metal tone): bedroom, jewellery sorted gold-tone and silver-tone
- annotator_notes: Jewellery is sorted by tone. Gold pieces on the gold tray, silver pieces on the silver tray, whatever kind of jewellery it is.
  receptacles: [gold tray, silver tray]
  room: bedroom
  seen_objects: [gold necklace, silver bracelet, gold ring, silver watch, gold earrings, silver hoop earrings]
  seen_placements:
  - [gold necklace, gold tray]
  - [silver bracelet, silver tray]
  - [gold ring, gold tray]
  - [silver watch, silver tray]
  - [gold earrings, gold tray]
  - [silver hoop earrings, silver tray]
  tags: [attribute, colour]
  unseen_objects: [silver necklace, gold bracelet, silver ring, gold watch, gold hoop earrings, silver anklet]
  unseen_placements:
  - [silver necklace, silver tray]
  - [gold bracelet, gold tray]
  - [silver ring, silver tray]
  - [gold watch, gold tray]
  - [gold hoop earrings, gold tray]
  - [silver anklet, silver tray]

# 07 size (implied by the object): home office, small things in the drawer, big things on the shelf
- annotator_notes: Small things that would get lost go in the desk drawer; big, bulky things go on the bookshelf.
  receptacles: [desk drawer, bookshelf]
  room: home office
  seen_objects: [paper clips, ream of printer paper, USB stick, archive box, eraser, ring binder, sticky notes]
  seen_placements:
  - [paper clips, desk drawer]
  - [ream of printer paper, bookshelf]
  - [USB stick, desk drawer]
  - [archive box, bookshelf]
  - [eraser, desk drawer]
  - [ring binder, bookshelf]
  - [sticky notes, desk drawer]
  tags: [attribute, size]
  unseen_objects: [push pins, encyclopedia, SD card, magazine file box, rubber bands, lever arch file]
  unseen_placements:
  - [push pins, desk drawer]
  - [encyclopedia, bookshelf]
  - [SD card, desk drawer]
  - [magazine file box, bookshelf]
  - [rubber bands, desk drawer]
  - [lever arch file, bookshelf]

# 08 size (size words): kitchen, large cookware low, small cookware high
- annotator_notes: Big and heavy cookware goes in the lower cabinet, small pieces in the upper cabinet, whatever kind of pot, pan or bowl it is.
  receptacles: [upper cabinet, lower cabinet]
  room: kitchen
  seen_objects: [large pot, small bowl, large mixing bowl, small saucepan, big frying pan, mini muffin tin]
  seen_placements:
  - [large pot, lower cabinet]
  - [small bowl, upper cabinet]
  - [large mixing bowl, lower cabinet]
  - [small saucepan, upper cabinet]
  - [big frying pan, lower cabinet]
  - [mini muffin tin, upper cabinet]
  tags: [attribute, size]
  unseen_objects: [big bowl, small frying pan, large saucepan, small pot, large muffin tin, small mixing bowl, large salad bowl]
  unseen_placements:
  - [big bowl, lower cabinet]
  - [small frying pan, upper cabinet]
  - [large saucepan, lower cabinet]
  - [small pot, upper cabinet]
  - [large muffin tin, lower cabinet]
  - [small mixing bowl, upper cabinet]
  - [large salad bowl, lower cabinet]

# 09 size (implied by the object): garage, hand tools on the pegboard, big machines on the floor
- annotator_notes: Anything small enough to hang goes on the pegboard; big machines stand in the floor corner.
  receptacles: [pegboard, floor corner]
  room: garage
  seen_objects: [lawn mower, pliers, wheelbarrow, tape measure, snow blower, screwdriver, hand saw]
  seen_placements:
  - [lawn mower, floor corner]
  - [pliers, pegboard]
  - [wheelbarrow, floor corner]
  - [tape measure, pegboard]
  - [snow blower, floor corner]
  - [screwdriver, pegboard]
  - [hand saw, pegboard]
  tags: [attribute, size]
  unseen_objects: [hammer, pressure washer, wrench, air compressor, utility knife, generator, shop vacuum]
  unseen_placements:
  - [hammer, pegboard]
  - [pressure washer, floor corner]
  - [wrench, pegboard]
  - [air compressor, floor corner]
  - [utility knife, pegboard]
  - [generator, floor corner]
  - [shop vacuum, floor corner]

# 10 size (size words): kids' room, big toys in the big bin, small toys in the small basket
- annotator_notes: Big toys go in the big bin and small toys in the small basket, whatever the toy is.
  receptacles: [big bin, small basket]
  room: kids' room
  seen_objects: [big teddy bear, mini car, large dump truck, small ball, big ball, small teddy bear, tiny doll]
  seen_placements:
  - [big teddy bear, big bin]
  - [mini car, small basket]
  - [large dump truck, big bin]
  - [small ball, small basket]
  - [big ball, big bin]
  - [small teddy bear, small basket]
  - [tiny doll, small basket]
  tags: [attribute, size]
  unseen_objects: [large doll, mini dump truck, giant stuffed giraffe, little rubber duck, big toy car, tiny teddy bear]
  unseen_placements:
  - [large doll, big bin]
  - [mini dump truck, small basket]
  - [giant stuffed giraffe, big bin]
  - [little rubber duck, small basket]
  - [big toy car, big bin]
  - [tiny teddy bear, small basket]

# 11 size (size words): bathroom, travel sizes in the travel bag, full sizes in the cabinet
- annotator_notes: Travel-size and mini toiletries stay packed in the travel bag; full-size bottles go in the bathroom cabinet.
  receptacles: [travel bag, bathroom cabinet]
  room: bathroom
  seen_objects: [travel-size shampoo, full-size shampoo, mini toothpaste, large body lotion, small sunscreen, family-size toothpaste]
  seen_placements:
  - [travel-size shampoo, travel bag]
  - [full-size shampoo, bathroom cabinet]
  - [mini toothpaste, travel bag]
  - [large body lotion, bathroom cabinet]
  - [small sunscreen, travel bag]
  - [family-size toothpaste, bathroom cabinet]
  tags: [attribute, size]
  unseen_objects: [mini body lotion, full-size sunscreen, travel-size conditioner, large conditioner, travel-size mouthwash, big bottle of mouthwash]
  unseen_placements:
  - [mini body lotion, travel bag]
  - [full-size sunscreen, bathroom cabinet]
  - [travel-size conditioner, travel bag]
  - [large conditioner, bathroom cabinet]
  - [travel-size mouthwash, travel bag]
  - [big bottle of mouthwash, bathroom cabinet]

# 12 material: kitchen recycling by material
- annotator_notes: Recycling is sorted by material. Glass in the glass bin, metal in the metal bin, paper and cardboard in the paper bin.
  receptacles: [glass bin, metal bin, paper bin]
  room: kitchen
  seen_objects: [glass jar, tin can, newspaper, wine bottle, aluminium foil, cardboard box, soda can]
  seen_placements:
  - [glass jar, glass bin]
  - [tin can, metal bin]
  - [newspaper, paper bin]
  - [wine bottle, glass bin]
  - [aluminium foil, metal bin]
  - [cardboard box, paper bin]
  - [soda can, metal bin]
  tags: [attribute, material]
  unseen_objects: [metal jar lid, beer bottle, cereal box, beer can, paper bag, pickle jar, magazine]
  unseen_placements:
  - [metal jar lid, metal bin]
  - [beer bottle, glass bin]
  - [cereal box, paper bin]
  - [beer can, metal bin]
  - [paper bag, paper bin]
  - [pickle jar, glass bin]
  - [magazine, paper bin]

# 13 material: kitchen, wooden utensils in the crock (hand-washed), metal ones in the drawer
- annotator_notes: Wooden utensils never go in the dishwasher, so they stand in the crock by the stove. Metal utensils go in the utensil drawer.
  receptacles: [crock by the stove, utensil drawer]
  room: kitchen
  seen_objects: [wooden spoon, metal whisk, wooden spatula, stainless steel ladle, wooden salad servers, metal tongs]
  seen_placements:
  - [wooden spoon, crock by the stove]
  - [metal whisk, utensil drawer]
  - [wooden spatula, crock by the stove]
  - [stainless steel ladle, utensil drawer]
  - [wooden salad servers, crock by the stove]
  - [metal tongs, utensil drawer]
  tags: [attribute, material]
  unseen_objects: [metal spoon, wooden ladle, metal spatula, wooden tongs, steel potato masher, olive wood stirring paddle]
  unseen_placements:
  - [metal spoon, utensil drawer]
  - [wooden ladle, crock by the stove]
  - [metal spatula, utensil drawer]
  - [wooden tongs, crock by the stove]
  - [steel potato masher, utensil drawer]
  - [olive wood stirring paddle, crock by the stove]

# 14 material: lab bench, glassware in the glass cabinet, plasticware in the drawer
- annotator_notes: Glassware goes in the glass cabinet, plasticware in the plastics drawer, whatever the piece is.
  receptacles: [glass cabinet, plastics drawer]
  room: lab
  seen_objects: [glass beaker, plastic beaker, glass graduated cylinder, plastic centrifuge tube, glass pipette, plastic petri dish]
  seen_placements:
  - [glass beaker, glass cabinet]
  - [plastic beaker, plastics drawer]
  - [glass graduated cylinder, glass cabinet]
  - [plastic centrifuge tube, plastics drawer]
  - [glass pipette, glass cabinet]
  - [plastic petri dish, plastics drawer]
  tags: [attribute, material]
  unseen_objects: [glass petri dish, plastic graduated cylinder, glass Erlenmeyer flask, plastic pipette, glass funnel, plastic funnel]
  unseen_placements:
  - [glass petri dish, glass cabinet]
  - [plastic graduated cylinder, plastics drawer]
  - [glass Erlenmeyer flask, glass cabinet]
  - [plastic pipette, plastics drawer]
  - [glass funnel, glass cabinet]
  - [plastic funnel, plastics drawer]

# 15 material (fabric): laundry room, wool and silk hand-washed, cotton and denim in the machine
- annotator_notes: Delicate fabrics (wool, cashmere, silk) are hand-washed in the basin; cotton and denim go in the washing machine.
  receptacles: [hand-wash basin, washing machine]
  room: laundry room
  seen_objects: [wool sweater, cotton t-shirt, wool socks, cotton socks, silk blouse, denim jeans, cashmere scarf]
  seen_placements:
  - [wool sweater, hand-wash basin]
  - [cotton t-shirt, washing machine]
  - [wool socks, hand-wash basin]
  - [cotton socks, washing machine]
  - [silk blouse, hand-wash basin]
  - [denim jeans, washing machine]
  - [cashmere scarf, hand-wash basin]
  tags: [attribute, material]
  unseen_objects: [cotton sweater, silk scarf, cotton scarf, merino wool leggings, cotton pajamas, silk pillowcase, denim jacket]
  unseen_placements:
  - [cotton sweater, washing machine]
  - [silk scarf, hand-wash basin]
  - [cotton scarf, washing machine]
  - [merino wool leggings, hand-wash basin]
  - [cotton pajamas, washing machine]
  - [silk pillowcase, hand-wash basin]
  - [denim jacket, washing machine]

# 16 state (clean / dirty): kitchen, dirty dishes in the dishwasher, clean ones in the cabinet
- annotator_notes: Dirty or used dishes go in the dishwasher; clean dishes go back in the kitchen cabinet.
  receptacles: [dishwasher, kitchen cabinet]
  room: kitchen
  seen_objects: [dirty plate, clean bowl, dirty mug, clean glass, used plate, clean plate]
  seen_placements:
  - [dirty plate, dishwasher]
  - [clean bowl, kitchen cabinet]
  - [dirty mug, dishwasher]
  - [clean glass, kitchen cabinet]
  - [used plate, dishwasher]
  - [clean plate, kitchen cabinet]
  tags: [attribute, state]
  unseen_objects: [clean mug, dirty bowl, used glass, clean serving dish, dirty serving dish, clean teacup]
  unseen_placements:
  - [clean mug, kitchen cabinet]
  - [dirty bowl, dishwasher]
  - [used glass, dishwasher]
  - [clean serving dish, kitchen cabinet]
  - [dirty serving dish, dishwasher]
  - [clean teacup, kitchen cabinet]

# 17 state (new / used up): home office, fresh batteries in the drawer, dead ones to recycling
- annotator_notes: New batteries are kept in the junk drawer; dead, used or spent batteries go in the battery recycling box.
  receptacles: [junk drawer, battery recycling box]
  room: home office
  seen_objects: [new AA batteries, dead AA batteries, new 9V battery, used coin battery, fresh AAA batteries, spent AAA batteries]
  seen_placements:
  - [new AA batteries, junk drawer]
  - [dead AA batteries, battery recycling box]
  - [new 9V battery, junk drawer]
  - [used coin battery, battery recycling box]
  - [fresh AAA batteries, junk drawer]
  - [spent AAA batteries, battery recycling box]
  tags: [attribute, state]
  unseen_objects: [dead 9V battery, new coin battery, used AA battery, unopened pack of AAA batteries, dead D batteries, new C batteries]
  unseen_placements:
  - [dead 9V battery, battery recycling box]
  - [new coin battery, junk drawer]
  - [used AA battery, battery recycling box]
  - [unopened pack of AAA batteries, junk drawer]
  - [dead D batteries, battery recycling box]
  - [new C batteries, junk drawer]

# 18 state (sealed / opened / expired): hospital supply room
- annotator_notes: Sealed, unopened, in-date supplies go back on the supply shelf. Anything opened or expired goes in the discard bin, whatever it is.
  receptacles: [supply shelf, discard bin]
  room: hospital supply room
  seen_objects: [sealed gauze pads, opened gauze pads, sealed syringes, expired bandages, unopened saline flush, opened syringe pack, expired saline flush]
  seen_placements:
  - [sealed gauze pads, supply shelf]
  - [opened gauze pads, discard bin]
  - [sealed syringes, supply shelf]
  - [expired bandages, discard bin]
  - [unopened saline flush, supply shelf]
  - [opened syringe pack, discard bin]
  - [expired saline flush, discard bin]
  tags: [attribute, state]
  unseen_objects: [sealed bandages, opened bandages, expired syringes, unopened gauze pads, opened catheter kit, sealed catheter kit, expired gauze pads]
  unseen_placements:
  - [sealed bandages, supply shelf]
  - [opened bandages, discard bin]
  - [expired syringes, discard bin]
  - [unopened gauze pads, supply shelf]
  - [opened catheter kit, discard bin]
  - [sealed catheter kit, supply shelf]
  - [expired gauze pads, discard bin]

# 19 state (full / empty / charged / dead): camping gear after a trip
- annotator_notes: After a trip, anything full or charged goes back in the camping box, ready to go. Anything empty or dead goes on the to-refill shelf.
  receptacles: [camping box, to-refill shelf]
  room: garage
  seen_objects: [full propane canister, empty propane canister, full water jug, empty water jug, charged headlamp, dead headlamp]
  seen_placements:
  - [full propane canister, camping box]
  - [empty propane canister, to-refill shelf]
  - [full water jug, camping box]
  - [empty water jug, to-refill shelf]
  - [charged headlamp, camping box]
  - [dead headlamp, to-refill shelf]
  tags: [attribute, state]
  unseen_objects: [empty fuel bottle, charged power bank, full fuel bottle, dead power bank, empty butane canister, full water bottle]
  unseen_placements:
  - [empty fuel bottle, to-refill shelf]
  - [charged power bank, camping box]
  - [full fuel bottle, camping box]
  - [dead power bank, to-refill shelf]
  - [empty butane canister, to-refill shelf]
  - [full water bottle, camping box]

# 20 owner: entryway, each child's things in their own cubby
- annotator_notes: Each child's things go in that child's cubby.
  receptacles: [Tom's cubby, Leo's cubby, Mia's cubby]
  room: entryway
  seen_objects: [Tom's backpack, Leo's baseball glove, Mia's ballet shoes, Tom's rain jacket, Leo's backpack, Mia's lunchbox]
  seen_placements:
  - [Tom's backpack, Tom's cubby]
  - [Leo's baseball glove, Leo's cubby]
  - [Mia's ballet shoes, Mia's cubby]
  - [Tom's rain jacket, Tom's cubby]
  - [Leo's backpack, Leo's cubby]
  - [Mia's lunchbox, Mia's cubby]
  tags: [attribute, owner]
  unseen_objects: [Leo's rain jacket, Mia's backpack, Tom's lunchbox, Tom's baseball glove, Mia's rain boots, Leo's water bottle]
  unseen_placements:
  - [Leo's rain jacket, Leo's cubby]
  - [Mia's backpack, Mia's cubby]
  - [Tom's lunchbox, Tom's cubby]
  - [Tom's baseball glove, Tom's cubby]
  - [Mia's rain boots, Mia's cubby]
  - [Leo's water bottle, Leo's cubby]

# 21 owner (receptacles silent): shared bathroom, Ana's things left, Ben's things right
- annotator_notes: Ana and Ben share a bathroom. Ana's things go on the left shelf, Ben's things on the right shelf.
  receptacles: [left shelf, right shelf]
  room: bathroom
  seen_objects: [Ana's toothbrush, Ben's razor, Ana's face cream, Ben's toothbrush, Ana's hairbrush, Ben's deodorant]
  seen_placements:
  - [Ana's toothbrush, left shelf]
  - [Ben's razor, right shelf]
  - [Ana's face cream, left shelf]
  - [Ben's toothbrush, right shelf]
  - [Ana's hairbrush, left shelf]
  - [Ben's deodorant, right shelf]
  tags: [attribute, owner]
  unseen_objects: [Ana's deodorant, Ben's face cream, Ben's hairbrush, Ana's razor, Ana's shampoo, Ben's mouthwash]
  unseen_placements:
  - [Ana's deodorant, left shelf]
  - [Ben's face cream, right shelf]
  - [Ben's hairbrush, right shelf]
  - [Ana's razor, left shelf]
  - [Ana's shampoo, left shelf]
  - [Ben's mouthwash, right shelf]

# 22 owner (with a shared default): lab bench shared by Kim and Priya
- annotator_notes: Kim's things go in Kim's drawer and Priya's things in Priya's drawer. Things that belong to nobody in particular go on the shared shelf.
  receptacles: [Kim's drawer, Priya's drawer, shared shelf]
  room: lab
  seen_objects: [Kim's pipettes, Priya's lab notebook, box of gloves, Kim's lab notebook, Priya's pipettes, pH meter, Priya's safety glasses]
  seen_placements:
  - [Kim's pipettes, Kim's drawer]
  - [Priya's lab notebook, Priya's drawer]
  - [box of gloves, shared shelf]
  - [Kim's lab notebook, Kim's drawer]
  - [Priya's pipettes, Priya's drawer]
  - [pH meter, shared shelf]
  - [Priya's safety glasses, Priya's drawer]
  tags: [attribute, owner]
  unseen_objects: [Kim's safety glasses, box of pipette tips, Priya's marker, Kim's timer, paper towels, Priya's timer, Kim's calculator]
  unseen_placements:
  - [Kim's safety glasses, Kim's drawer]
  - [box of pipette tips, shared shelf]
  - [Priya's marker, Priya's drawer]
  - [Kim's timer, Kim's drawer]
  - [paper towels, shared shelf]
  - [Priya's timer, Priya's drawer]
  - [Kim's calculator, Kim's drawer]

# 23 owner (owners grouped): folding laundry, parents' clothes and kids' clothes
- annotator_notes: Folded laundry goes by whose it is. Mom's and dad's clothes go in the parents' closet; Emma's and Noah's clothes go in the kids' dresser.
  receptacles: [parents' closet, kids' dresser]
  room: bedroom
  seen_objects: [dad's socks, Emma's socks, mom's sweater, Noah's shirt, dad's shirt, Emma's sweater, Noah's pajamas]
  seen_placements:
  - [dad's socks, parents' closet]
  - [Emma's socks, kids' dresser]
  - [mom's sweater, parents' closet]
  - [Noah's shirt, kids' dresser]
  - [dad's shirt, parents' closet]
  - [Emma's sweater, kids' dresser]
  - [Noah's pajamas, kids' dresser]
  tags: [attribute, owner]
  unseen_objects: [mom's socks, Noah's sweater, dad's pajamas, Emma's shirt, mom's pajamas, Noah's socks]
  unseen_placements:
  - [mom's socks, parents' closet]
  - [Noah's sweater, kids' dresser]
  - [dad's pajamas, parents' closet]
  - [Emma's shirt, kids' dresser]
  - [mom's pajamas, parents' closet]
  - [Noah's socks, kids' dresser]

# 24 frequency: kitchen, everyday appliances on the counter, once-a-year ones up high
- annotator_notes: Things used every day stay on the countertop; things used once or twice a year go in the top cabinet.
  receptacles: [countertop, top cabinet]
  room: kitchen
  seen_objects: [coffee maker, turkey roasting pan, toaster, fondue set, kettle, ice cream maker, holiday cookie cutters]
  seen_placements:
  - [coffee maker, countertop]
  - [turkey roasting pan, top cabinet]
  - [toaster, countertop]
  - [fondue set, top cabinet]
  - [kettle, countertop]
  - [ice cream maker, top cabinet]
  - [holiday cookie cutters, top cabinet]
  tags: [attribute, frequency]
  unseen_objects: [microwave, pasta maker, knife block, punch bowl, salt and pepper shakers, Thanksgiving platter]
  unseen_placements:
  - [microwave, countertop]
  - [pasta maker, top cabinet]
  - [knife block, countertop]
  - [punch bowl, top cabinet]
  - [salt and pepper shakers, countertop]
  - [Thanksgiving platter, top cabinet]

# 25 frequency: home office, everyday things on the desk, rarely needed papers in the closet box
- annotator_notes: What I use every day stays on the desk; documents I need once in a few years go in the box in the closet.
  receptacles: [desk, closet box]
  room: home office
  seen_objects: [keyboard, old tax returns, computer mouse, warranty documents, pen cup, notepad, house deed]
  seen_placements:
  - [keyboard, desk]
  - [old tax returns, closet box]
  - [computer mouse, desk]
  - [warranty documents, closet box]
  - [pen cup, desk]
  - [notepad, desk]
  - [house deed, closet box]
  tags: [attribute, frequency]
  unseen_objects: [headphones, birth certificate, webcam, insurance policy papers, phone charger, passport, coffee mug]
  unseen_placements:
  - [headphones, desk]
  - [birth certificate, closet box]
  - [webcam, desk]
  - [insurance policy papers, closet box]
  - [phone charger, desk]
  - [passport, closet box]
  - [coffee mug, desk]

# 26 frequency: bathroom, daily toiletries on the counter, occasional things under the sink
- annotator_notes: Daily toiletries stay on the counter; things used only now and then go in the cabinet under the sink.
  receptacles: [counter, under-sink cabinet]
  room: bathroom
  seen_objects: [toothbrush, hair dye kit, toothpaste, first aid kit, hand soap, teeth whitening kit, face wash]
  seen_placements:
  - [toothbrush, counter]
  - [hair dye kit, under-sink cabinet]
  - [toothpaste, counter]
  - [first aid kit, under-sink cabinet]
  - [hand soap, counter]
  - [teeth whitening kit, under-sink cabinet]
  - [face wash, counter]
  tags: [attribute, frequency]
  unseen_objects: [deodorant, lice comb, mouthwash, hair removal wax kit, dental floss, drain cleaner, face moisturizer, spare shower curtain]
  unseen_placements:
  - [deodorant, counter]
  - [lice comb, under-sink cabinet]
  - [mouthwash, counter]
  - [hair removal wax kit, under-sink cabinet]
  - [dental floss, counter]
  - [drain cleaner, under-sink cabinet]
  - [face moisturizer, counter]
  - [spare shower curtain, under-sink cabinet]

# 27 hazard (flammable / toxic): garage, dangerous things in the locked cabinet
- annotator_notes: Anything flammable or poisonous goes in the locked metal cabinet, away from the kids. Everything else goes on the open shelf.
  receptacles: [locked metal cabinet, open shelf]
  room: garage
  seen_objects: [gasoline can, garden gloves, rat poison, flower pots, paint thinner, bungee cords, bleach, birdseed]
  seen_placements:
  - [gasoline can, locked metal cabinet]
  - [garden gloves, open shelf]
  - [rat poison, locked metal cabinet]
  - [flower pots, open shelf]
  - [paint thinner, locked metal cabinet]
  - [bungee cords, open shelf]
  - [bleach, locked metal cabinet]
  - [birdseed, open shelf]
  tags: [attribute, hazard]
  unseen_objects: [lighter fluid, watering can, weed killer, tennis balls, antifreeze, sponges, insecticide spray]
  unseen_placements:
  - [lighter fluid, locked metal cabinet]
  - [watering can, open shelf]
  - [weed killer, locked metal cabinet]
  - [tennis balls, open shelf]
  - [antifreeze, locked metal cabinet]
  - [sponges, open shelf]
  - [insecticide spray, locked metal cabinet]

# 28 hazard (sharp): classroom art corner, sharp things in the teacher's locked drawer
- annotator_notes: Anything sharp goes in the teacher's locked drawer; everything safe for the children goes in the supply bin.
  receptacles: [teacher's locked drawer, supply bin]
  room: classroom
  seen_objects: [box cutter, glue stick, craft knife, crayons, sewing needles, construction paper, safety scissors]
  seen_placements:
  - [box cutter, teacher's locked drawer]
  - [glue stick, supply bin]
  - [craft knife, teacher's locked drawer]
  - [crayons, supply bin]
  - [sewing needles, teacher's locked drawer]
  - [construction paper, supply bin]
  - [safety scissors, supply bin]
  tags: [attribute, hazard]
  unseen_objects: [utility knife, markers, thumbtacks, pipe cleaners, sewing pins, pointed metal scissors, modelling clay]
  unseen_placements:
  - [utility knife, teacher's locked drawer]
  - [markers, supply bin]
  - [thumbtacks, teacher's locked drawer]
  - [pipe cleaners, supply bin]
  - [sewing pins, teacher's locked drawer]
  - [pointed metal scissors, teacher's locked drawer]
  - [modelling clay, supply bin]

# 29 temperature (storage temperature): kitchen groceries
- annotator_notes: Groceries go where they keep. Frozen food in the freezer, perishable food that needs cold in the fridge, shelf-stable food in the pantry.
  receptacles: [freezer, fridge, pantry]
  room: kitchen
  seen_objects: [frozen peas, milk, rice, ice cream, raw chicken, canned beans, frozen pizza, yogurt, dried pasta]
  seen_placements:
  - [frozen peas, freezer]
  - [milk, fridge]
  - [rice, pantry]
  - [ice cream, freezer]
  - [raw chicken, fridge]
  - [canned beans, pantry]
  - [frozen pizza, freezer]
  - [yogurt, fridge]
  - [dried pasta, pantry]
  tags: [attribute, temperature]
  unseen_objects: [frozen chicken nuggets, butter, cereal, frozen blueberries, cheddar cheese, fresh pasta, canned tuna, popsicles]
  unseen_placements:
  - [frozen chicken nuggets, freezer]
  - [butter, fridge]
  - [cereal, pantry]
  - [frozen blueberries, freezer]
  - [cheddar cheese, fridge]
  - [fresh pasta, fridge]
  - [canned tuna, pantry]
  - [popsicles, freezer]

# 30 fragility: moving house, breakables in the bubble-wrap box
- annotator_notes: When packing, anything that can break goes in the bubble-wrap box; everything sturdy goes in a regular box.
  receptacles: [bubble-wrap box, regular box]
  room: living room
  seen_objects: [wine glasses, books, ceramic vase, towels, china plates, plastic containers, framed photo, shoes]
  seen_placements:
  - [wine glasses, bubble-wrap box]
  - [books, regular box]
  - [ceramic vase, bubble-wrap box]
  - [towels, regular box]
  - [china plates, bubble-wrap box]
  - [plastic containers, regular box]
  - [framed photo, bubble-wrap box]
  - [shoes, regular box]
  tags: [attribute, fragility]
  unseen_objects: [crystal bowl, blankets, porcelain teapot, plastic cups, mirror, board games, glass ornaments, plastic plates]
  unseen_placements:
  - [crystal bowl, bubble-wrap box]
  - [blankets, regular box]
  - [porcelain teapot, bubble-wrap box]
  - [plastic cups, regular box]
  - [mirror, bubble-wrap box]
  - [board games, regular box]
  - [glass ornaments, bubble-wrap box]
  - [plastic plates, regular box]

# 31 function: art studio, tools sorted by what they do
- annotator_notes: Tools are sorted by what they do. Cutting tools in the cutting tray, drawing tools in the drawing jar, things that stick in the adhesives box.
  receptacles: [cutting tray, drawing jar, adhesives box]
  room: art studio
  seen_objects: [scissors, pencil, glue stick, craft knife, charcoal stick, masking tape]
  seen_placements:
  - [scissors, cutting tray]
  - [pencil, drawing jar]
  - [glue stick, adhesives box]
  - [craft knife, cutting tray]
  - [charcoal stick, drawing jar]
  - [masking tape, adhesives box]
  tags: [function]
  unseen_objects: [rotary cutter, pastel crayon, double-sided tape, fineliner pen, pinking shears, spray adhesive, hot glue gun]
  unseen_placements:
  - [rotary cutter, cutting tray]
  - [pastel crayon, drawing jar]
  - [double-sided tape, adhesives box]
  - [fineliner pen, drawing jar]
  - [pinking shears, cutting tray]
  - [spray adhesive, adhesives box]
  - [hot glue gun, adhesives box]

# 32 category (subcategory): restaurant bar, spirits, wines and soft drinks
- annotator_notes: Behind the bar, spirits go on the back shelf, wines in the wine rack, soft drinks in the drinks cooler.
  receptacles: [back shelf, wine rack, drinks cooler]
  room: restaurant
  seen_objects: [vodka, merlot, cola, gin, chardonnay, lemonade, whiskey]
  seen_placements:
  - [vodka, back shelf]
  - [merlot, wine rack]
  - [cola, drinks cooler]
  - [gin, back shelf]
  - [chardonnay, wine rack]
  - [lemonade, drinks cooler]
  - [whiskey, back shelf]
  tags: [subcategory, category]
  unseen_objects: [rum, pinot noir, ginger ale, tequila, sauvignon blanc, iced tea, rosé wine, root beer]
  unseen_placements:
  - [rum, back shelf]
  - [pinot noir, wine rack]
  - [ginger ale, drinks cooler]
  - [tequila, back shelf]
  - [sauvignon blanc, wine rack]
  - [iced tea, drinks cooler]
  - [rosé wine, wine rack]
  - [root beer, drinks cooler]

# 33 function: hospital supply room, supplies by the job they are for
- annotator_notes: Supplies are shelved by use. Wound care on the wound care shelf, IV therapy supplies on the IV shelf, protective equipment in the PPE bin.
  receptacles: [wound care shelf, IV shelf, PPE bin]
  room: hospital supply room
  seen_objects: [gauze roll, IV tubing, surgical mask, adhesive bandages, saline IV bag, disposable gloves, IV catheter, isolation gown]
  seen_placements:
  - [gauze roll, wound care shelf]
  - [IV tubing, IV shelf]
  - [surgical mask, PPE bin]
  - [adhesive bandages, wound care shelf]
  - [saline IV bag, IV shelf]
  - [disposable gloves, PPE bin]
  - [IV catheter, IV shelf]
  - [isolation gown, PPE bin]
  tags: [function]
  unseen_objects: [face shield, burn dressing, IV extension tubing, N95 respirator, hydrocolloid dressing, dextrose IV bag, shoe covers]
  unseen_placements:
  - [face shield, PPE bin]
  - [burn dressing, wound care shelf]
  - [IV extension tubing, IV shelf]
  - [N95 respirator, PPE bin]
  - [hydrocolloid dressing, wound care shelf]
  - [dextrose IV bag, IV shelf]
  - [shoe covers, PPE bin]

# 34 category: wardrobe, shoes, hats and other accessories
- annotator_notes: Shoes go on the shoe rack, hats on the hat shelf, other accessories (belts, ties and the like) in the accessory drawer.
  receptacles: [shoe rack, hat shelf, accessory drawer]
  room: bedroom
  seen_objects: [sneakers, baseball cap, belt, boots, beanie, tie, sun hat]
  seen_placements:
  - [sneakers, shoe rack]
  - [baseball cap, hat shelf]
  - [belt, accessory drawer]
  - [boots, shoe rack]
  - [beanie, hat shelf]
  - [tie, accessory drawer]
  - [sun hat, hat shelf]
  tags: [category]
  unseen_objects: [loafers, fedora, bow tie, suspenders, flip-flops, beret, high heels]
  unseen_placements:
  - [loafers, shoe rack]
  - [fedora, hat shelf]
  - [bow tie, accessory drawer]
  - [suspenders, accessory drawer]
  - [flip-flops, shoe rack]
  - [beret, hat shelf]
  - [high heels, shoe rack]

# 35 mixed (hazard first, then colour): workshop, sharp tools locked away, other tools by colour
- annotator_notes: Sharp tools go in the locked drawer whatever their colour. Every other tool goes in the bin of its colour.
  receptacles: [locked drawer, red bin, blue bin]
  room: workshop
  seen_objects: [red tape measure, blue spirit level, red utility knife, red hammer, blue clamp, blue chisel, red hand saw]
  seen_placements:
  - [red tape measure, red bin]
  - [blue spirit level, blue bin]
  - [red utility knife, locked drawer]
  - [red hammer, red bin]
  - [blue clamp, blue bin]
  - [blue chisel, locked drawer]
  - [red hand saw, locked drawer]
  tags: [attribute, mixed]
  unseen_objects: [blue utility knife, blue hammer, red chisel, red clamp, blue tape measure, red spirit level, blue razor scraper]
  unseen_placements:
  - [blue utility knife, locked drawer]
  - [blue hammer, blue bin]
  - [red chisel, locked drawer]
  - [red clamp, red bin]
  - [blue tape measure, blue bin]
  - [red spirit level, red bin]
  - [blue razor scraper, locked drawer]

# 36 mixed (state first, then owner): kids' room, broken toys to the repair box, others to their owner's bin
- annotator_notes: Anything broken goes in the repair box, no matter whose it is. Otherwise Lily's toys go in Lily's bin and Sam's toys in Sam's bin.
  receptacles: [Lily's bin, Sam's bin, repair box]
  room: kids' room
  seen_objects: [Lily's doll, Sam's robot, Sam's broken kite, Lily's puzzle, Sam's toy train, Lily's broken music box]
  seen_placements:
  - [Lily's doll, Lily's bin]
  - [Sam's robot, Sam's bin]
  - [Sam's broken kite, repair box]
  - [Lily's puzzle, Lily's bin]
  - [Sam's toy train, Sam's bin]
  - [Lily's broken music box, repair box]
  tags: [attribute, mixed]
  unseen_objects: [Lily's toy train, Sam's puzzle, Lily's broken robot, Sam's kite, Sam's broken doll, Lily's music box]
  unseen_placements:
  - [Lily's toy train, Lily's bin]
  - [Sam's puzzle, Sam's bin]
  - [Lily's broken robot, repair box]
  - [Sam's kite, Sam's bin]
  - [Sam's broken doll, repair box]
  - [Lily's music box, Lily's bin]

# 37 mixed (temperature first, then category): restaurant walk-in, frozen things to the freezer, fresh meat and produce apart
- annotator_notes: Anything frozen goes straight into the freezer. Fresh meat goes in the meat drawer and fresh fruit and vegetables in the produce drawer.
  receptacles: [freezer, meat drawer, produce drawer]
  room: restaurant
  seen_objects: [frozen shrimp, chicken thighs, lettuce, frozen spinach, ground beef, carrots, frozen corn]
  seen_placements:
  - [frozen shrimp, freezer]
  - [chicken thighs, meat drawer]
  - [lettuce, produce drawer]
  - [frozen spinach, freezer]
  - [ground beef, meat drawer]
  - [carrots, produce drawer]
  - [frozen corn, freezer]
  tags: [attribute, category, mixed]
  unseen_objects: [frozen chicken breasts, pork chops, fresh spinach, frozen strawberries, bell peppers, steak, frozen meatballs, cucumbers]
  unseen_placements:
  - [frozen chicken breasts, freezer]
  - [pork chops, meat drawer]
  - [fresh spinach, produce drawer]
  - [frozen strawberries, freezer]
  - [bell peppers, produce drawer]
  - [steak, meat drawer]
  - [frozen meatballs, freezer]
  - [cucumbers, produce drawer]

# 38 mixed (state and hazard): lab bench waste, used sharps, used consumables and new stock
- annotator_notes: Used sharp things go in the sharps container; other used consumables go in the biohazard bin; new, unused supplies go back in the supply drawer.
  receptacles: [sharps container, biohazard bin, supply drawer]
  room: lab
  seen_objects: [used needle, used pipette tips, new pipette tips, used scalpel blade, used culture plate, new needle, unused culture plate]
  seen_placements:
  - [used needle, sharps container]
  - [used pipette tips, biohazard bin]
  - [new pipette tips, supply drawer]
  - [used scalpel blade, sharps container]
  - [used culture plate, biohazard bin]
  - [new needle, supply drawer]
  - [unused culture plate, supply drawer]
  tags: [attribute, mixed]
  unseen_objects: [used razor blade, new scalpel blade, used centrifuge tube, sterile unused centrifuge tube, used syringe needle, used gloves, new box of gloves]
  unseen_placements:
  - [used razor blade, sharps container]
  - [new scalpel blade, supply drawer]
  - [used centrifuge tube, biohazard bin]
  - [sterile unused centrifuge tube, supply drawer]
  - [used syringe needle, sharps container]
  - [used gloves, biohazard bin]
  - [new box of gloves, supply drawer]

# 39 mixed (function first, then owner): shared home office, printer supplies together, the rest by owner
- annotator_notes: Printer supplies (paper, ink, toner) all go in the printer cabinet, whoever bought them. Anything else goes on its owner's shelf.
  receptacles: [Ana's shelf, Maria's shelf, printer cabinet]
  room: home office
  seen_objects: [Ana's notebook, Maria's calculator, Ana's printer paper, Maria's notebook, Ana's headphones, Maria's ink cartridge, toner cartridge]
  seen_placements:
  - [Ana's notebook, Ana's shelf]
  - [Maria's calculator, Maria's shelf]
  - [Ana's printer paper, printer cabinet]
  - [Maria's notebook, Maria's shelf]
  - [Ana's headphones, Ana's shelf]
  - [Maria's ink cartridge, printer cabinet]
  - [toner cartridge, printer cabinet]
  tags: [attribute, function, mixed]
  unseen_objects: [Maria's headphones, Ana's calculator, Maria's printer paper, Ana's toner cartridge, Maria's planner, Ana's ink cartridge, photo paper]
  unseen_placements:
  - [Maria's headphones, Maria's shelf]
  - [Ana's calculator, Ana's shelf]
  - [Maria's printer paper, printer cabinet]
  - [Ana's toner cartridge, printer cabinet]
  - [Maria's planner, Maria's shelf]
  - [Ana's ink cartridge, printer cabinet]
  - [photo paper, printer cabinet]

# 40 mixed (hazard first, then size): camping gear in the garage
- annotator_notes: Fuel and anything flammable goes to the outdoor shed. Of the rest, big gear goes on the top shelf and small gear in the gear bin.
  receptacles: [outdoor shed, top shelf, gear bin]
  room: garage
  seen_objects: [propane canister, tent, headlamp, sleeping bag, lighter fluid, pocket knife, cooler, compass]
  seen_placements:
  - [propane canister, outdoor shed]
  - [tent, top shelf]
  - [headlamp, gear bin]
  - [sleeping bag, top shelf]
  - [lighter fluid, outdoor shed]
  - [pocket knife, gear bin]
  - [cooler, top shelf]
  - [compass, gear bin]
  tags: [attribute, mixed]
  unseen_objects: [butane canister, large backpack, whistle, fire starter cubes, folding camp chair, water filter, carabiner, air mattress]
  unseen_placements:
  - [butane canister, outdoor shed]
  - [large backpack, top shelf]
  - [whistle, gear bin]
  - [fire starter cubes, outdoor shed]
  - [folding camp chair, top shelf]
  - [water filter, gear bin]
  - [carabiner, gear bin]
  - [air mattress, top shelf]
